/* HPDOb2 FMU: the observer glue of hpdob_observer_fmu.h with order 2. */
#define HPDOB_OBSERVER_ORDER 2
#include "hpdob_variables.h"
#include "hpdob_observer_fmu.h"
