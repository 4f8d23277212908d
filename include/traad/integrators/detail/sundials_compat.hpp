#pragma once
/// \file
/// Everything traad's CVODES layer does differently on SUNDIALS 6 (Debian's 6.4.1) and 7, in
/// one place:
///
/// | what                          | SUNDIALS 6                              | SUNDIALS 7                                   |
/// |-------------------------------|-----------------------------------------|----------------------------------------------|
/// | create a context              | `SUNContext_Create(NULL, &ctx)`         | `SUNContext_Create(SUN_COMM_NULL, &ctx)`     |
/// | catch error/warning messages  | `CVodeSetErrHandlerFn` per CVODES memory (forward and each backward one) | `SUNContext_PushErrHandler` once per context |
/// | real and boolean types        | `realtype`, `booleantype` (and the `sun` names) | only `sunrealtype`, `sunbooleantype`  |
///
/// traad writes `sunrealtype`, `sunbooleantype` and `sunindextype` everywhere (SUNDIALS 6 has
/// them too) and calls the two functions below for the rest. Messages go to a `MessageSink`
/// instead of stderr, so a failure becomes an exception carrying SUNDIALS' own words.

#include <string>

#include <cvodes/cvodes.h>
#include <sundials/sundials_config.h>
#include <sundials/sundials_context.h>
#if SUNDIALS_VERSION_MAJOR >= 7
#include <sundials/sundials_errors.h>
#endif

namespace traad::sundials::detail {

/// Receives SUNDIALS' messages: the last error (negative code) is kept for the exception that
/// reports it; warnings are counted, not printed.
struct MessageSink {
    std::string last_error;   ///< text of the last error message
    int last_error_code = 0;  ///< its code (the function's return flag), 0 if none
    long warnings = 0;        ///< number of warnings received

    void receive(int code, const char* function, const char* message) {
        if (code < 0) {
            last_error.assign(function ? function : "?").append(": ").append(message ? message : "");
            last_error_code = code;
        } else {
            ++warnings;
        }
    }
};

/// SUNContext_Create for either version (no MPI communicator).
inline int create_context(SUNContext* ctx) {
#if SUNDIALS_VERSION_MAJOR >= 7
    return SUNContext_Create(SUN_COMM_NULL, ctx);
#else
    return SUNContext_Create(nullptr, ctx);
#endif
}

#if SUNDIALS_VERSION_MAJOR >= 7
inline void context_message_handler(int /*line*/, const char* function, const char* /*file*/, const char* message,
                                    SUNErrCode code, void* sink, SUNContext /*ctx*/) {
    static_cast<MessageSink*>(sink)->receive(static_cast<int>(code), function, message);
}
#else
inline void cvode_message_handler(int code, const char* /*module*/, const char* function, char* message,
                                  void* sink) {
    static_cast<MessageSink*>(sink)->receive(code, function, message);
}
#endif

/// SUNDIALS 7: routes the context's messages to `sink` (replacing the stderr logger).
/// SUNDIALS 6: nothing to do here (see `route_cvode_messages`). Returns a SUNDIALS flag.
inline int route_context_messages([[maybe_unused]] SUNContext ctx, [[maybe_unused]] MessageSink* sink) {
#if SUNDIALS_VERSION_MAJOR >= 7
    const int flag = SUNContext_ClearErrHandlers(ctx);
    if (flag != 0) return flag;
    return SUNContext_PushErrHandler(ctx, context_message_handler, sink);
#else
    return 0;
#endif
}

/// SUNDIALS 6: routes the messages of one CVODES memory (forward or backward) to `sink`.
/// SUNDIALS 7: nothing to do (the context does it). Returns a CVODES flag.
inline int route_cvode_messages([[maybe_unused]] void* cvode_mem, [[maybe_unused]] MessageSink* sink) {
#if SUNDIALS_VERSION_MAJOR >= 7
    return 0;
#else
    return CVodeSetErrHandlerFn(cvode_mem, cvode_message_handler, sink);
#endif
}

}  // namespace traad::sundials::detail
