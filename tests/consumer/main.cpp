// Downstream smoke program: d/dx (x*x) at x = 3 must be 6. Returns 0 iff it is.
#if __has_include(<traad/traad.hpp>)
#include <traad/traad.hpp>
#endif
#include <traad/autodiff/dual.hpp>

#include <cstdio>

int main() {
    const traad::Dual<double, 1> x = traad::seed<1>(3.0, 0);  // dx/dx = 1
    const traad::Dual<double, 1> y = x * x;
    std::printf("traad consumer: d(x*x)/dx at 3 = %g\n", y.d[0]);
    return y.d[0] == 6.0 ? 0 : 1;
}
