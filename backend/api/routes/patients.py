"""Patient profiles of the caller's organisation."""

from __future__ import annotations

import uuid
from typing import Annotated

from fastapi import APIRouter, Query, Request, Response
from fastapi.exceptions import RequestValidationError
from sqlalchemy import Select, bindparam, or_, select

from backend.api.audit import audit
from backend.api.crud import apply_update, flush_or_conflict, get_owned
from backend.api.deps import (
    READ_ACCESS_SECURITY,
    SIGNED_IN_ORGANISATION,
    CurrentPrincipal,
    ReadAccessDep,
    SessionDep,
)
from backend.api.pagination import Cursor, Limit, paginate_rows
from backend.core.errors import FieldError
from backend.db.models import Patient, Plan
from backend.fhir_import import FhirMappingError, patient_create_from_fhir
from backend.schemas.common import Page, stored_page
from backend.schemas.integrations import FhirImport
from backend.schemas.patients import PatientCreate, PatientPublic, PatientUpdate

router = APIRouter(prefix="/patients", tags=["patients"])


def _duplicate(external_id: str) -> FieldError:
    return FieldError(("body", "external_id"), f"a patient with MRN {external_id!r} already exists in your organisation", 409)


#: the list's page serialised from its rows by pydantic's core (``stored_page``); FastAPI would validate
#: each row with ``PatientPublic``'s Python checks, then once more, and serialise on another thread
PATIENT_PAGE = stored_page(PatientPublic)


def _patients_of(organisation) -> tuple[Select, Select]:
    """The organisation's patients, and those whose MRN or notes contain a ``pattern``; the columns in
    ``PatientPublic``'s order, the JSON's."""
    mine = select(*(Patient.__table__.c[name] for name in PatientPublic.model_fields)).where(
        Patient.organisation_id == organisation)
    return mine, mine.where(or_(Patient.external_id.ilike(bindparam("pattern")),
                                Patient.notes.ilike(bindparam("pattern"))))


#: the list's statements, built once (``paginate_rows``): of the principal's organisation, and of the
#: signed-in user's, whose page is also the sign-in's check (``ReadAccess``)
_OF_ORGANISATION = _patients_of(bindparam("organisation_id"))
_OF_SIGNED_IN_USER = _patients_of(SIGNED_IN_ORGANISATION)


@router.get("", response_model=Page[PatientPublic], openapi_extra=READ_ACCESS_SECURITY)
async def list_patients(
    *, access: ReadAccessDep, limit: Limit = 50, cursor: Cursor = None,
    q: Annotated[str | None, Query(max_length=200, description="Searches the MRN and the notes")] = None,
) -> Response:
    """Patients, newest first; ``q`` searches the MRN and the notes."""
    mine, matching = _OF_ORGANISATION if access.checked else _OF_SIGNED_IN_USER
    if q:
        rows, count, next_cursor = await paginate_rows(access, matching, Patient, limit, cursor,
                                                       pattern=f"%{q.strip()}%")
    else:
        rows, count, next_cursor = await paginate_rows(access, mine, Patient, limit, cursor)
    page = {"data": rows, "count": count, "next_cursor": next_cursor}
    return Response(PATIENT_PAGE.dump_json(page), media_type="application/json")


@router.post("", response_model=PatientPublic, status_code=201)
def create_patient(*, session: SessionDep, principal: CurrentPrincipal, request: Request, body: PatientCreate):
    """Create a patient profile."""
    patient = Patient(organisation_id=principal.organisation_id, **body.model_dump())
    session.add(patient)
    flush_or_conflict(session, _duplicate(body.external_id))
    audit(session, principal, "create", "patient", patient.id, request)
    return patient


@router.get("/{patient_id}", response_model=PatientPublic)
def read_patient(*, session: SessionDep, principal: CurrentPrincipal, request: Request, patient_id: uuid.UUID):
    """One patient."""
    patient = get_owned(session, Patient, patient_id, principal, "Patient")
    audit(session, principal, "view", "patient", patient.id, request)
    return patient


@router.patch("/{patient_id}", response_model=PatientPublic)
def update_patient(*, session: SessionDep, principal: CurrentPrincipal, request: Request, patient_id: uuid.UUID,
                   body: PatientUpdate):
    """Change some fields of a patient."""
    patient = get_owned(session, Patient, patient_id, principal, "Patient")
    apply_update(patient, body)
    flush_or_conflict(session, _duplicate(patient.external_id))
    audit(session, principal, "update", "patient", patient.id, request,
          detail="fields: " + ", ".join(sorted(body.model_dump(exclude_unset=True))))
    return patient


@router.delete("/{patient_id}", status_code=204)
def delete_patient(*, session: SessionDep, principal: CurrentPrincipal, request: Request, patient_id: uuid.UUID):
    """Delete a patient (their jobs are kept, unlinked)."""
    patient = get_owned(session, Patient, patient_id, principal, "Patient")
    if session.scalar(select(Plan.id).where(Plan.patient_id == patient.id).limit(1)):
        raise FieldError(("path", "patient_id"), "this patient has plans; delete the plans first", 409)
    session.delete(patient)
    audit(session, principal, "delete", "patient", patient_id, request, detail=patient.external_id)
    return Response(status_code=204)


@router.post("/import/fhir", response_model=PatientPublic, status_code=201)
def import_fhir_patient(*, session: SessionDep, principal: CurrentPrincipal, request: Request, body: FhirImport):
    """Create a patient from a FHIR R4 Patient (or Bundle) with height/weight Observations; 422 lists
    every mapping problem at its FHIR location."""
    try:
        create = patient_create_from_fhir(body)
    except FhirMappingError as exc:
        raise RequestValidationError(exc.errors) from exc
    patient = Patient(organisation_id=principal.organisation_id, **create.model_dump())
    session.add(patient)
    flush_or_conflict(session, _duplicate(create.external_id))
    audit(session, principal, "import", "patient", patient.id, request, detail="FHIR")
    return patient
