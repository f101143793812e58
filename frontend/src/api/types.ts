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
export type AdminJobPublic = Schemas["AdminJobPublic"];
export type SubtaskPublic = Schemas["SubtaskPublic"];
export type JobStatus = Schemas["JobStatus"];
export type HealthPublic = Schemas["Health"];
export type Reference = Schemas["Reference"];
/** A knee job's 3D scene, its `knee-scene.json` artifact. */
export type KneeScene = Schemas["KneeScene"];
export type SceneFrame = Schemas["SceneFrame"];
export type ScenePose = Schemas["ScenePose"];

export const TERMINAL_JOB_STATUSES: readonly JobStatus[] = ["succeeded", "failed", "cancelled"];

export type HipImplantCreate = Schemas["HipImplantCreate"];
export type HipImplantUpdate = Schemas["HipImplantUpdate"];
export type HipImplantPublic = Schemas["HipImplantPublic"];
export type PlanCreate = Schemas["PlanCreate"];
/** One entry of a plan's `activities`: predicted, uploaded or recorded. */
export type PlanActivity = NonNullable<PlanCreate["activities"]>[number];
export type PlanPublic = Schemas["PlanPublic"];
export type PlanStatus = Schemas["PlanStatus"];
export type PlanResult = Schemas["PlanResult"];
export type PredictedActivity = Schemas["PredictedActivity"];
export type UploadedActivity = Schemas["UploadedActivity"];
export type RecordedActivity = Schemas["RecordedActivity"];
export type UploadPublic = Schemas["UploadPublic"];
export type WorkerPublic = Schemas["WorkerPublic"];
export type UserCreate = Schemas["UserCreate"];
export type UserUpdate = Schemas["UserUpdate"];
export type Role = Schemas["Role"];
export type ApiKeyPublic = Schemas["ApiKeyPublic"];
export type ApiKeyCreated = Schemas["ApiKeyCreated"];
export type OrganisationPublic = Schemas["OrganisationPublic"];
export type AuditEventPublic = Schemas["AuditEventPublic"];
export type JobKindPublic = Schemas["JobKindPublic"];
export type ConditionPublic = Schemas["ConditionPublic"];

// Results, as the API's response models type them (units in field names or descriptions).
export type CupGrids = Schemas["CupGrids"];
export type CupOptimum = Schemas["CupOptimum"];
export type OptimaRow = Schemas["OptimaRow"];
export type LimitingFrame = Schemas["LimitingFrame"];
export type TiltSweep = Schemas["TiltSweep"];
export type PredictedMotion = Schemas["PredictedMotion"];
export type RecordedMotion = Schemas["RecordedMotion"];
export type PlanCupResult = Schemas["PlanCupResult"];

export const TERMINAL_PLAN_STATUSES: readonly PlanStatus[] = [
  "succeeded",
  "needs_review",
  "failed",
  "cancelled",
];
/** A finished plan with a result to read: succeeded, or every step ran but a solve did not converge. */
export const RESULT_PLAN_STATUSES: readonly PlanStatus[] = ["succeeded", "needs_review"];

export type KneePlanPart = Schemas["KneePlanPart"];
export type PlanKneeResult = Schemas["PlanKneeResult"];
export type KneeBands = Schemas["KneeBands"];
export type KneeFrame = Schemas["KneeFrame"];
export type KneeImplantPublic = Schemas["KneeImplantPublic"];
export type ContactSpherePublic = Schemas["ContactSpherePublic"];
