"""Map a FHIR R4 ``Patient`` and its ``Observation``s (LOINC 8302-2 body height, 29463-7 body weight)
onto an ArthroPlan patient profile, with every mapping problem reported against its FHIR field.

Parsing and validation of the resources is done by ``fhir.resources`` (its R4B models, which are
wire-compatible with R4 for these resources).
"""

from __future__ import annotations

from datetime import date, datetime
from typing import Any

from fhir.resources.R4B.bundle import Bundle
from fhir.resources.R4B.observation import Observation
from fhir.resources.R4B.patient import Patient as FhirPatient
from pydantic import ValidationError

from backend.schemas.integrations import FhirImport
from backend.schemas.patients import PatientCreate

LOINC = "http://loinc.org"
HEIGHT_CODE, WEIGHT_CODE = "8302-2", "29463-7"
#: UCUM unit -> factor to metres / kilograms
HEIGHT_UNITS = {"m": 1.0, "cm": 0.01, "mm": 0.001, "[in_i]": 0.0254, "in": 0.0254}
WEIGHT_UNITS = {"kg": 1.0, "g": 0.001, "[lb_av]": 0.45359237, "lb": 0.45359237}


class FhirMappingError(ValueError):
    def __init__(self, errors: list[dict[str, Any]]) -> None:
        super().__init__("; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in errors))
        self.errors = errors


def _err(loc: tuple, msg: str) -> dict[str, Any]:
    return {"loc": ("body", *loc), "msg": msg, "type": "fhir_mapping"}


def _validation_errors(exc: ValidationError, loc: tuple) -> list[dict[str, Any]]:
    return [_err((*loc, *e["loc"]), e["msg"]) for e in exc.errors(include_url=False)]


def _resources(body: FhirImport) -> tuple[tuple, dict, list[tuple[tuple, dict]]]:
    """(loc of the Patient, the Patient JSON, [(loc, Observation JSON)])."""
    resource = body.resource
    observations = [(("observations", i), o) for i, o in enumerate(body.observations)]
    if resource.get("resourceType") == "Bundle":
        try:
            Bundle.model_validate(resource)
        except ValidationError as exc:
            raise FhirMappingError(_validation_errors(exc, ("resource",))) from exc
        patient = None
        for i, entry in enumerate(resource.get("entry", [])):
            item = entry.get("resource", {})
            loc = ("resource", "entry", i, "resource")
            if item.get("resourceType") == "Patient" and patient is None:
                patient = (loc, item)
            elif item.get("resourceType") == "Observation":
                observations.append((loc, item))
        if patient is None:
            raise FhirMappingError([_err(("resource", "entry"), "the Bundle holds no Patient resource")])
        return patient[0], patient[1], observations
    if resource.get("resourceType") != "Patient":
        raise FhirMappingError([_err(("resource", "resourceType"),
                                     f"expected Patient or Bundle, got {resource.get('resourceType')!r}")])
    return ("resource",), resource, observations


def _codes(observation: Observation) -> set[tuple[str, str]]:
    return {(c.system or "", c.code or "") for c in (observation.code.coding or [])}


def _when(observation: Observation) -> datetime:
    value = observation.effectiveDateTime or (observation.issued if hasattr(observation, "issued") else None)
    if isinstance(value, datetime):
        return value.replace(tzinfo=None)
    if isinstance(value, date):
        return datetime(value.year, value.month, value.day)
    return datetime.min


def _quantity(observations, code: str, units: dict[str, float], what: str, errors: list) -> float | None:  # noqa: ANN001
    """The most recent matching Observation's value converted to SI; None (with an error) if unusable."""
    matching = [(loc, o) for loc, o in observations if (LOINC, code) in _codes(o)]
    if not matching:
        return None
    loc, latest = max(matching, key=lambda item: _when(item[1]))
    quantity = latest.valueQuantity
    if quantity is None or quantity.value is None:
        errors.append(_err((*loc, "valueQuantity"), f"the {what} Observation has no valueQuantity"))
        return None
    unit = quantity.code or quantity.unit or ""
    if unit not in units:
        errors.append(_err((*loc, "valueQuantity", "code"),
                           f"{what} unit {unit!r} is not supported; use one of {', '.join(units)}"))
        return None
    return float(quantity.value) * units[unit]


def patient_create_from_fhir(body: FhirImport) -> PatientCreate:
    """The patient profile, or ``FhirMappingError`` listing every problem with its FHIR location."""
    patient_loc, patient_json, observation_items = _resources(body)
    errors: list[dict[str, Any]] = []
    try:
        patient = FhirPatient.model_validate(patient_json)
    except ValidationError as exc:
        raise FhirMappingError(_validation_errors(exc, patient_loc)) from exc
    observations = []
    for loc, item in observation_items:
        try:
            observations.append((loc, Observation.model_validate(item)))
        except ValidationError as exc:
            errors += _validation_errors(exc, loc)

    identifiers = [i for i in (patient.identifier or []) if i.value]
    if body.mrn_system:
        identifiers = [i for i in identifiers if i.system == body.mrn_system]
    if not identifiers:
        errors.append(_err((*patient_loc, "identifier"), "no identifier" + (
            f" with system {body.mrn_system!r}" if body.mrn_system else "") + " to use as the MRN"))
    if patient.gender not in ("female", "male"):
        errors.append(_err((*patient_loc, "gender"), f"gender {patient.gender!r} cannot be used: the musculoskeletal "
                                                     "models need female or male"))
    if patient.birthDate is None:
        errors.append(_err((*patient_loc, "birthDate"), "birthDate is required for the birth year"))
    height_m = _quantity(observations, HEIGHT_CODE, HEIGHT_UNITS, "body height", errors)
    mass_kg = _quantity(observations, WEIGHT_CODE, WEIGHT_UNITS, "body weight", errors)
    if height_m is None and not any("height" in e["msg"] for e in errors):
        errors.append(_err(("observations",), f"no body height Observation (LOINC {HEIGHT_CODE})"))
    if mass_kg is None and not any("weight" in e["msg"] for e in errors):
        errors.append(_err(("observations",), f"no body weight Observation (LOINC {WEIGHT_CODE})"))
    if errors:
        raise FhirMappingError(errors)
    birth = patient.birthDate
    values = {
        "external_id": identifiers[0].value, "sex": patient.gender,
        "birth_year": birth.year if isinstance(birth, date) else int(str(birth)[:4]),
        "height_m": round(height_m, 4), "mass_kg": round(mass_kg, 3), "operated_side": body.operated_side,
        "standing_pelvic_tilt_deg": body.standing_pelvic_tilt_deg, "sitting_pelvic_tilt_deg": body.sitting_pelvic_tilt_deg,
        "notes": f"Imported from FHIR Patient/{patient.id}" if patient.id else "Imported from FHIR",
    }
    source = {"external_id": (*patient_loc, "identifier"), "sex": (*patient_loc, "gender"),
              "birth_year": (*patient_loc, "birthDate"), "height_m": ("observations", HEIGHT_CODE),
              "mass_kg": ("observations", WEIGHT_CODE)}
    try:
        return PatientCreate.model_validate(values)
    except ValidationError as exc:
        raise FhirMappingError([
            _err(source.get(str(e["loc"][0]), (str(e["loc"][0]),)), f"{e['loc'][0]}: {e['msg']}")
            for e in exc.errors(include_url=False)]) from exc
