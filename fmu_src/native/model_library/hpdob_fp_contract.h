/* No floating-point contraction: every a * b + c is a rounded product, then a rounded sum.
 *
 * A compiler may fuse a multiply and an add into one FMA instruction (one rounding instead of two)
 * where the target has it (x86_64 with -march=haswell or later, every aarch64); the last bits then
 * differ from the Python core's, which never fuses.  So that the bits do not depend on the flags or
 * the target of whoever compiles these sources, every C file includes this header first:
 *   - clang (and zig cc), and any compiler that follows C99 7.12.2: the standard pragma;
 *   - GCC, which ignores the standard pragma: its own pragma for the functions that follow;
 *   - MSVC: its fp_contract pragma.
 * A pragma at file scope holds to the end of the translation unit, so including it twice is harmless.
 */
#if defined(__clang__)
#pragma STDC FP_CONTRACT OFF
#elif defined(__GNUC__)
#pragma GCC optimize("fp-contract=off")
#elif defined(_MSC_VER)
#pragma fp_contract(off)
#else
#pragma STDC FP_CONTRACT OFF
#endif
