/* The noise generator of the Python core, bit for bit: CPython's random.Random (MT19937 seeded by
 * init_by_array with the 32-bit words of the seed, random() with 53 bits, gauss() with its cached
 * second value).  The state is pointer-free (memcpy it to save it) and maps one to one onto
 * random.Random().getstate() == (3, (mt[0], ..., mt[623], index), gauss_next or None). */
#ifndef HPDOB_RANDOM_H
#define HPDOB_RANDOM_H

#include <stdint.h>

#define HPDOB_MT_N 624

typedef struct {
    uint32_t mt[HPDOB_MT_N];
    int32_t index;          /* getstate()[1][624] */
    int32_t has_gauss_next; /* 0: gauss_next is None */
    double gauss_next;
} HpdobRng;

/* random.Random(seed) for an integer seed (CPython uses |seed|). */
void hpdob_rng_seed(HpdobRng *rng, uint64_t seed);
/* Random.getrandbits(32): the next tempered MT19937 word. */
uint32_t hpdob_rng_genrand_uint32(HpdobRng *rng);
/* Random.random(): (a >> 5, b >> 6) of two words, in [0, 1) with 53 bits. */
double hpdob_rng_random(HpdobRng *rng);
/* Random.gauss(mu, sigma), CPython 3.11 Lib/random.py. */
double hpdob_rng_gauss(HpdobRng *rng, double mu, double sigma);

#endif
