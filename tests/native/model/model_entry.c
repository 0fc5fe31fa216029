/* Test entry points of the native model library: the struct sizes the C compiler sees, so that the
 * ctypes mirrors of tests/native/model/model_lib.py are checked against the headers. */
#include <stddef.h>
#include <string.h>

#include "hpdob.h"

size_t hpdob_test_sizeof(const char *name);

#define SIZE_OF(type) if (strcmp(name, #type) == 0) return sizeof(type)

size_t hpdob_test_sizeof(const char *name)
{
    SIZE_OF(HpdobReason);
    SIZE_OF(HpdobDiscreteServo);
    SIZE_OF(HpdobLoopCoefficients);
    SIZE_OF(HpdobObserverParams);
    SIZE_OF(HpdobObserverState);
    SIZE_OF(HpdobRng);
    SIZE_OF(HpdobDisturbanceParams);
    SIZE_OF(HpdobPlantParams);
    SIZE_OF(HpdobSensorParams);
    SIZE_OF(HpdobReferenceParams);
    SIZE_OF(HpdobControllerParams);
    SIZE_OF(HpdobPlantSample);
    return 0;
}
