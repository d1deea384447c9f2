/* DELIBERATELY BROKEN variant of zone_lease.pml: a restarted voter votes at once, forgetting
 * the promise it made before its crash (no recovery wait).  SPIN must find two drones inside.
 * Yields are off here so that the counterexample is this bug and not the yield race that
 * zone_lease.pml itself exhibits (docs/zone-lease.md, Model). */
#define RECOVER 0
#define YIELD 0
#define EMAX 0
#include "zone_lease.pml"
