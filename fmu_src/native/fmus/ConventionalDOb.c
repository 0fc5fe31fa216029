/* ConventionalDOb FMU: the observer glue of hpdob_observer_fmu.h with order 0. */
#define HPDOB_OBSERVER_ORDER 0
#include "hpdob_variables.h"
#include "hpdob_observer_fmu.h"
