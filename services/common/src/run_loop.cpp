#include "reflex/service/run_loop.h"

#include <iostream>

namespace reflex::service::detail {

void report_lcm_error(const char* program) { std::cerr << program << ": LCM error\n"; }

}  // namespace reflex::service::detail
