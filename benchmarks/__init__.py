"""One script per subject, each printing its figures (docs/performance.md). They compute in
the commands' numerics (numerics.py): portable unless LAELAPS_NUMERICS=native."""
import numerics

numerics.configure()
