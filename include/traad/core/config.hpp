#pragma once
/// \file
/// Compiler hints used by traad's hot loops.
///
/// `TRAAD_NO_LOOP_CARRIED_DEPENDENCE` before a loop promises the compiler that no iteration
/// reads what another writes (reading and writing the same index, as in an in-place update,
/// is allowed). Without it, loops over many arrays need more run-time alias checks than GCC
/// is willing to emit, and stay scalar.

#if defined(__clang__)
#define TRAAD_NO_LOOP_CARRIED_DEPENDENCE _Pragma("clang loop vectorize(enable)")
#elif defined(__GNUC__)
#define TRAAD_NO_LOOP_CARRIED_DEPENDENCE _Pragma("GCC ivdep")
#else
#define TRAAD_NO_LOOP_CARRIED_DEPENDENCE
#endif

/// `TRAAD_FLATTEN` after a lambda's parameter list inlines everything it calls (GCC, Clang):
/// the dual-number instantiations of a model are too large for the default inliner.
#if defined(__GNUC__)
#define TRAAD_FLATTEN __attribute__((flatten))
#else
#define TRAAD_FLATTEN
#endif
