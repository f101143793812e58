"""Organisations (hospitals). Admins list and create them."""

from __future__ import annotations

from fastapi import APIRouter, HTTPException
from sqlalchemy import select

from backend.api.deps import AdminPrincipal, SessionDep
from backend.db.models import Organisation
from backend.schemas.common import Page
from backend.schemas.users import OrganisationCreate, OrganisationPublic

router = APIRouter(prefix="/organisations", tags=["organisations"])


@router.get("", response_model=Page[OrganisationPublic])
def list_organisations(*, session: SessionDep, admin: AdminPrincipal):
    """All organisations."""
    rows = list(session.scalars(select(Organisation).order_by(Organisation.name)))
    return Page(data=rows, count=len(rows))


@router.post("", response_model=OrganisationPublic, status_code=201)
def create_organisation(*, session: SessionDep, admin: AdminPrincipal, body: OrganisationCreate):
    """Create an organisation."""
    if session.scalar(select(Organisation).where(Organisation.name == body.name)):
        raise HTTPException(409, detail=f"name: an organisation named {body.name!r} already exists")
    org = Organisation(name=body.name)
    session.add(org)
    session.flush()
    return org
