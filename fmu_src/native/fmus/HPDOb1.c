/* HPDOb1 FMU: the observer glue of hpdob_observer_fmu.h with order 1. */
#define HPDOB_OBSERVER_ORDER 1
#include "hpdob_variables.h"
#include "hpdob_observer_fmu.h"
