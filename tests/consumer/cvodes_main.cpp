// Downstream smoke program for the cvodes component: traad::cvodes must bring the SUNDIALS
// headers and libraries (SUNDIALS 6: SUNContext_Create(NULL, …); 7: SUN_COMM_NULL).
#include <cvodes/cvodes.h>
#include <nvector/nvector_serial.h>
#include <sundials/sundials_config.h>

#include <cstdio>

int main() {
    SUNContext ctx = nullptr;
#if SUNDIALS_VERSION_MAJOR >= 7
    if (SUNContext_Create(SUN_COMM_NULL, &ctx) != 0) return 1;
#else
    if (SUNContext_Create(nullptr, &ctx) != 0) return 1;
#endif
    N_Vector y = N_VNew_Serial(2, ctx);
    void* mem = CVodeCreate(CV_BDF, ctx);
    const bool ok = y != nullptr && mem != nullptr;
    CVodeFree(&mem);
    N_VDestroy(y);
    SUNContext_Free(&ctx);
    std::printf("traad consumer: CVODES %s\n", ok ? "ok" : "failed");
    return ok ? 0 : 1;
}
