/* The noise generator of the Python core: CPython 3.11's random.Random, bit for bit
 * (Modules/_randommodule.c for MT19937, its seeding and random(); Lib/random.py for gauss()). */
#include "hpdob_random.h"

#include <math.h>

#define MT_M 397
#define MATRIX_A 0x9908b0dfU
#define UPPER_MASK 0x80000000U
#define LOWER_MASK 0x7fffffffU

static void init_genrand(HpdobRng *rng, uint32_t s)
{
    uint32_t *mt = rng->mt;
    int i;
    mt[0] = s;
    for (i = 1; i < HPDOB_MT_N; ++i) {
        mt[i] = 1812433253U * (mt[i - 1] ^ (mt[i - 1] >> 30)) + (uint32_t)i;
    }
    rng->index = HPDOB_MT_N;
}

static void init_by_array(HpdobRng *rng, const uint32_t *key, int key_length)
{
    uint32_t *mt = rng->mt;
    int i = 1, j = 0, k;
    init_genrand(rng, 19650218U);
    for (k = HPDOB_MT_N > key_length ? HPDOB_MT_N : key_length; k; --k) {
        mt[i] = (mt[i] ^ ((mt[i - 1] ^ (mt[i - 1] >> 30)) * 1664525U)) + key[j] + (uint32_t)j; /* non linear */
        ++i;
        ++j;
        if (i >= HPDOB_MT_N) {
            mt[0] = mt[HPDOB_MT_N - 1];
            i = 1;
        }
        if (j >= key_length) {
            j = 0;
        }
    }
    for (k = HPDOB_MT_N - 1; k; --k) {
        mt[i] = (mt[i] ^ ((mt[i - 1] ^ (mt[i - 1] >> 30)) * 1566083941U)) - (uint32_t)i; /* non linear */
        ++i;
        if (i >= HPDOB_MT_N) {
            mt[0] = mt[HPDOB_MT_N - 1];
            i = 1;
        }
    }
    mt[0] = 0x80000000U; /* MSB is 1, assuring a non-zero initial array */
}

void hpdob_rng_seed(HpdobRng *rng, uint64_t seed)
{
    /* CPython: the key is the 32-bit words of |seed|, least significant first, at least one word. */
    uint32_t key[2];
    key[0] = (uint32_t)(seed & 0xffffffffU);
    key[1] = (uint32_t)(seed >> 32);
    init_by_array(rng, key, key[1] != 0 ? 2 : 1);
    rng->has_gauss_next = 0; /* Random.seed: self.gauss_next = None */
    rng->gauss_next = 0.0;
}

uint32_t hpdob_rng_genrand_uint32(HpdobRng *rng)
{
    static const uint32_t mag01[2] = { 0x0U, MATRIX_A };
    uint32_t *mt = rng->mt;
    uint32_t y;
    if (rng->index >= HPDOB_MT_N) { /* generate N words at one time */
        int kk;
        for (kk = 0; kk < HPDOB_MT_N - MT_M; ++kk) {
            y = (mt[kk] & UPPER_MASK) | (mt[kk + 1] & LOWER_MASK);
            mt[kk] = mt[kk + MT_M] ^ (y >> 1) ^ mag01[y & 0x1U];
        }
        for (; kk < HPDOB_MT_N - 1; ++kk) {
            y = (mt[kk] & UPPER_MASK) | (mt[kk + 1] & LOWER_MASK);
            mt[kk] = mt[kk + (MT_M - HPDOB_MT_N)] ^ (y >> 1) ^ mag01[y & 0x1U];
        }
        y = (mt[HPDOB_MT_N - 1] & UPPER_MASK) | (mt[0] & LOWER_MASK);
        mt[HPDOB_MT_N - 1] = mt[MT_M - 1] ^ (y >> 1) ^ mag01[y & 0x1U];
        rng->index = 0;
    }
    y = mt[rng->index++];
    y ^= (y >> 11);
    y ^= (y << 7) & 0x9d2c5680U;
    y ^= (y << 15) & 0xefc60000U;
    y ^= (y >> 18);
    return y;
}

double hpdob_rng_random(HpdobRng *rng)
{
    uint32_t a = hpdob_rng_genrand_uint32(rng) >> 5, b = hpdob_rng_genrand_uint32(rng) >> 6;
    return ((double)a * 67108864.0 + (double)b) * (1.0 / 9007199254740992.0);
}

double hpdob_rng_gauss(HpdobRng *rng, double mu, double sigma)
{
    /* Lib/random.py: cos(2 pi x) sqrt(-2 log(1 - y)) and sin(...) (the second value is cached) */
    static const double two_pi = 2.0 * 3.141592653589793; /* TWOPI = 2.0 * math.pi */
    double z;
    if (rng->has_gauss_next) {
        z = rng->gauss_next;
        rng->has_gauss_next = 0;
        rng->gauss_next = 0.0;
    } else {
        double x2pi = hpdob_rng_random(rng) * two_pi;
        double g2rad = sqrt(-2.0 * log(1.0 - hpdob_rng_random(rng)));
        z = cos(x2pi) * g2rad;
        rng->gauss_next = sin(x2pi) * g2rad;
        rng->has_gauss_next = 1;
    }
    return mu + z * sigma;
}
