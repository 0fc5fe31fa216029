/* The whole model library: include this, compile the hpdob_*.c files (C99, link with -lm). */
#ifndef HPDOB_H
#define HPDOB_H

#include "hpdob_bounds.h"
#include "hpdob_controller.h"
#include "hpdob_discretization.h"
#include "hpdob_errors.h"
#include "hpdob_observers.h"
#include "hpdob_plant.h"
#include "hpdob_random.h"
#include "hpdob_sampled_plant.h"
#include "hpdob_status.h"

#endif
