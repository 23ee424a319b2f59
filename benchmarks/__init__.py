"""One script per subject, each printing its figures (docs/performance.md). They compute in
the commands' numerics (services/numerics.py): portable unless LAELAPS_NUMERICS=native."""
from services import numerics

numerics.configure()
