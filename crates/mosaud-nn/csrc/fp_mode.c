/*
 * Flush-to-zero switch of the calling thread, for mosaud_nn::subnormals (see its module docs
 * for why this lives in C and what the mode means for Rust code).
 *
 * Each function returns 1 (on) or 0 (off), or -1 where this architecture has no such switch
 * here (nothing is changed then). mosaud_nn_ftz_set returns the state before the call.
 */

#include <stdint.h>

#if defined(__x86_64__) || defined(_M_X64)

#include <xmmintrin.h>

/* MXCSR bit 15 = FTZ (subnormal results become 0), bit 6 = DAZ (subnormal inputs read as 0). */
#define MOSAUD_FTZ_DAZ 0x8040u

static int ftz_daz_on(unsigned int csr) { return (csr & MOSAUD_FTZ_DAZ) == MOSAUD_FTZ_DAZ; }

int mosaud_nn_ftz_get(void) { return ftz_daz_on(_mm_getcsr()); }

int mosaud_nn_ftz_set(int on) {
    unsigned int old = _mm_getcsr();
    _mm_setcsr(on ? (old | MOSAUD_FTZ_DAZ) : (old & ~MOSAUD_FTZ_DAZ));
    return ftz_daz_on(old);
}

#elif defined(__aarch64__)

/* FPCR bit 24 = FZ (subnormal inputs and results flushed, single and double precision). */
#define MOSAUD_FZ ((uint64_t)1 << 24)

static uint64_t read_fpcr(void) {
    uint64_t v;
    __asm__ __volatile__("mrs %0, fpcr" : "=r"(v));
    return v;
}

static void write_fpcr(uint64_t v) { __asm__ __volatile__("msr fpcr, %0" : : "r"(v) : "memory"); }

int mosaud_nn_ftz_get(void) { return (read_fpcr() & MOSAUD_FZ) != 0; }

int mosaud_nn_ftz_set(int on) {
    uint64_t old = read_fpcr();
    write_fpcr(on ? (old | MOSAUD_FZ) : (old & ~MOSAUD_FZ));
    return (old & MOSAUD_FZ) != 0;
}

#else

int mosaud_nn_ftz_get(void) { return -1; }

int mosaud_nn_ftz_set(int on) {
    (void)on;
    return -1;
}

#endif
