/* Compiler portability of the compiled kernels (_dtw.c, _sparse.c): GCC, Clang and MSVC.
 *
 * Include after the system headers (glibc's <features.h>, which they pull in, defines __GLIBC__).
 *
 * MV_RESTRICT, MV_INLINE, MV_FORCE_INLINE: MSVC's C spells them __restrict, __inline and
 * __forceinline (it has no C99 `restrict` outside /std:c11, and no __attribute__); GCC and Clang
 * force the inlining the kernels' inner loops are written for; any other C99 compiler gets the
 * standard keywords and decides the inlining itself.
 *
 * MV_HAVE_CLONES: GCC/Clang function multi-versioning (__attribute__((target_clones(...)))): one
 * build for every x86-64, the AVX2 copy chosen when the module loads. It dispatches through an
 * ifunc, which only glibc's ELF loader resolves (musl, macOS and Windows have none), and it needs
 * GCC 11 / Clang 14 for the "arch=x86-64-v3" target; everywhere else the functions are built once
 * for the baseline CPU (same results, the compiler's own vectorisation). -DMV_NO_CLONES forces that
 * build where clones would work (to check the portable path: `gcc -std=c99 -pedantic -DMV_NO_CLONES`).
 */
#ifndef MV_PORTABLE_H
#define MV_PORTABLE_H

#if defined(_MSC_VER)
#define MV_RESTRICT __restrict
#define MV_INLINE __inline
#define MV_FORCE_INLINE __forceinline
#elif defined(__GNUC__)
#define MV_RESTRICT __restrict__
#define MV_INLINE inline
#define MV_FORCE_INLINE inline __attribute__((always_inline))
#else
#define MV_RESTRICT restrict
#define MV_INLINE inline
#define MV_FORCE_INLINE inline
#endif

#if defined(__x86_64__) && defined(__GLIBC__) && defined(__has_attribute) && !defined(MV_NO_CLONES)
#if __has_attribute(target_clones) && \
    ((defined(__clang__) && __clang_major__ >= 14) || (!defined(__clang__) && __GNUC__ >= 11))
#define MV_HAVE_CLONES 1
#endif
#endif
#ifndef MV_HAVE_CLONES
#define MV_HAVE_CLONES 0
#endif

#endif
