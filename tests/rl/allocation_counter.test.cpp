// The counting global operator new of the rl test executable (support/counting_new.hpp), for the
// allocation checks of the learners (shac.test.cpp).
#include "counting_new.hpp"
