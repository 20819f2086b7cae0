// Force-included into every file of the allocation check (tests/test_no_malloc.py): Eigen then
// counts a heap allocation made while `set_is_malloc_allowed(false)` holds as a failed assertion,
// and every assertion, bounds checks included, throws instead of being compiled out.
#pragma once

#include <stdexcept>

#define EIGEN_RUNTIME_NO_MALLOC
#define eigen_assert(x) \
  do {                  \
    if (!(x)) throw std::runtime_error("Eigen assertion failed: " #x); \
  } while (false)
