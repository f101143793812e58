/**
 * Short names for the API's schemas. `schema.d.ts` is generated from openapi/openapi.json
 * (`npm run gen:api`); this is the one place that knows the generated names, so a renamed schema
 * is fixed here and nowhere else.
 */
import type { components } from "./schema";

type Schemas = components["schemas"];

export type Token = Schemas["Token"];
export type UserPublic = Schemas["UserPublic"];
export type PatientCreate = Schemas["PatientCreate"];
export type PatientUpdate = Schemas["PatientUpdate"];
export type PatientPublic = Schemas["PatientPublic"];
export type PatientsPublic = Schemas["Page_PatientPublic_"];
export type JobPublic = Schemas["JobPublic"];
export type JobStatus = Schemas["JobStatus"];
export type JobResult = Schemas["JobResult"];
export type HealthPublic = Schemas["Health"];

export const TERMINAL_JOB_STATUSES: readonly JobStatus[] = ["succeeded", "failed", "cancelled"];
