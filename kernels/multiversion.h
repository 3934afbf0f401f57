#pragma once
/// @file
/// INSITU_HOT, the attribute of the kernels' hot loops (function multi-versioning, below). It
/// goes on a hot function's definition only, never on a declaration in a header: a declaration
/// with it makes GCC emit a resolver in every translation unit that calls the function, naming
/// clones that only the defining one has (as local symbols), and the link fails. Callers in
/// other files call the plain name, the resolver's.

// The hot loops are compiled twice on x86-64, for the baseline and for x86-64-v3 (AVX2, BMI2),
// and the loader picks one (GCC/Clang function multi-versioning). Without -ffast-math and in
// ISO C++ mode (no FP contraction) both compute the same IEEE operations: identical results.
// Not under ThreadSanitizer: the loader runs the clones' ifunc resolvers before TSan's runtime is
// up, and the instrumented resolver crashes the program at start (scripts/sanitize.sh thread).
#if defined(__x86_64__) && defined(__has_attribute) && !defined(__SANITIZE_THREAD__)
#if __has_attribute(target_clones)
#define INSITU_HOT __attribute__((target_clones("arch=x86-64-v3", "default")))
#endif
#endif
#ifndef INSITU_HOT
#define INSITU_HOT
#endif
