"""What the browser tests know about the seeded dev server: accounts, the demo patient, paths."""

from pathlib import Path

REPO_ROOT = Path(__file__).resolve().parents[2]
#: Screenshots and page HTML of failures, the layout screenshots, and the dev server's log.
ARTIFACTS_DIR = REPO_ROOT / "test-artifacts" / "browser"

#: Created at start-up from ARTHROPLAN_ADMIN_EMAIL / ARTHROPLAN_ADMIN_PASSWORD.
ADMIN_EMAIL = "admin@test.local"
ADMIN_PASSWORD = "admin-pass-123"
#: Seeded by the dev server (backend/seed.py).
SURGEON_EMAIL = "surgeon@demo.arthroplan.org"
SURGEON_PASSWORD = "demo-surgeon"
DEMO_ORGANISATION = "Demo Hospital"
DEMO_PATIENT_MRN = "DEMO-0001"
