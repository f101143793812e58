"""Users: the signed-in user, and user administration (admins)."""

from __future__ import annotations

import uuid

from fastapi import APIRouter, HTTPException
from sqlalchemy import func, select

from backend.api.audit import audit
from backend.api.deps import AdminPrincipal, CurrentUser, SessionDep
from backend.api.routes.auth import user_public
from backend.core.security import hash_password
from backend.db.models import Organisation, User
from backend.schemas.common import Page
from backend.schemas.users import UserCreate, UserPublic, UserUpdate

router = APIRouter(prefix="/users", tags=["users"])


@router.get("/me", response_model=UserPublic)
def read_me(*, user: CurrentUser) -> UserPublic:
    """The signed-in user."""
    return user_public(user)


@router.get("", response_model=Page[UserPublic])
def list_users(*, session: SessionDep, admin: AdminPrincipal, organisation_id: uuid.UUID | None = None):
    """All users (admins), optionally of one organisation."""
    stmt = select(User).order_by(User.email)
    if organisation_id:
        stmt = stmt.where(User.organisation_id == organisation_id)
    users = list(session.scalars(stmt))
    return Page(data=[user_public(u) for u in users], count=len(users))


@router.post("", response_model=UserPublic, status_code=201)
def create_user(*, session: SessionDep, admin: AdminPrincipal, body: UserCreate) -> UserPublic:
    """Create a user (admins)."""
    organisation_id = body.organisation_id or admin.organisation_id
    if session.get(Organisation, organisation_id) is None:
        raise HTTPException(404, detail="organisation_id: no such organisation")
    if session.scalar(select(User).where(func.lower(User.email) == body.email.lower())):
        raise HTTPException(409, detail=f"email: a user with e-mail {body.email} already exists")
    user = User(
        email=body.email.lower(),
        full_name=body.full_name,
        password_hash=hash_password(body.password),
        role=body.role,
        organisation_id=organisation_id,
    )
    session.add(user)
    session.flush()
    session.refresh(user)
    audit(session, admin, "create", "user", user.id, detail=f"{user.email} ({user.role.value})")
    return user_public(user)


@router.patch("/{user_id}", response_model=UserPublic)
def update_user(*, session: SessionDep, admin: AdminPrincipal, user_id: uuid.UUID, body: UserUpdate):
    """Change a user's name, password, role or active flag (admins)."""
    user = session.get(User, user_id)
    if user is None:
        raise HTTPException(404, detail="User not found")
    changes = body.model_dump(exclude_unset=True)
    if "password" in changes:
        password = changes.pop("password")
        if password is not None:
            user.password_hash = hash_password(password)
    for field, value in changes.items():
        if value is not None:
            setattr(user, field, value)
    session.flush()
    audit(session, admin, "update", "user", user.id,
          detail=f"{user.email}: " + ", ".join(sorted(body.model_dump(exclude_unset=True))))
    return user_public(user)
