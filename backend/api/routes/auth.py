"""Sign-in: OAuth2 password flow."""

from __future__ import annotations

from typing import Annotated

from fastapi import APIRouter, Depends, HTTPException, status
from fastapi.security import OAuth2PasswordRequestForm
from sqlalchemy import func, select

from backend.api.deps import CurrentPrincipal, SessionDep
from backend.core.security import create_access_token, verify_password
from backend.db.models import User
from backend.schemas.users import Token, UserPublic

router = APIRouter(prefix="/auth", tags=["auth"])


@router.post("/token", response_model=Token)
def token(*, session: SessionDep, form: Annotated[OAuth2PasswordRequestForm, Depends()]) -> Token:
    """Exchange an e-mail (``username``) and password for a bearer token."""
    user = session.scalar(select(User).where(func.lower(User.email) == form.username.strip().lower()))
    if user is None or not verify_password(form.password, user.password_hash):
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, detail="Incorrect e-mail or password")
    if not user.is_active:
        raise HTTPException(status.HTTP_401_UNAUTHORIZED, detail="This account has been deactivated")
    return Token(access_token=create_access_token(str(user.id)))


@router.get("/whoami", response_model=UserPublic | dict)
def whoami(*, principal: CurrentPrincipal):
    """Who the credentials belong to (a user, or an API key's organisation)."""
    if principal.user:
        return user_public(principal.user)
    return {"api_key": principal.api_key.prefix, "organisation_id": str(principal.organisation_id)}


def user_public(user: User) -> UserPublic:
    return UserPublic(
        id=user.id,
        email=user.email,
        full_name=user.full_name,
        role=user.role,
        is_active=user.is_active,
        organisation_id=user.organisation_id,
        organisation_name=user.organisation.name,
    )
