// reflex-calib command line: `imu`, `dynamics` and `thresholds` subcommands. In a library so that
// the tests run the exact code path of the executable (exit codes, output files) in-process.
#pragma once

#include <ostream>

namespace reflex::calib {

// Exit status: 0 success, 1 calibration failed on the input (message on err, no output written),
// 2 usage error.
int run_cli(int argc, const char* const* argv, std::ostream& out, std::ostream& err);

}  // namespace reflex::calib
