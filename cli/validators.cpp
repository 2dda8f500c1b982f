#include "cli/validators.hpp"

#include <fmt/format.h>

#include <cerrno>
#include <cmath>
#include <cstdlib>

namespace relayrig::cli {

CLI::Validator finite_number(const std::string& expected, std::function<bool(double)> inside,
                             const std::string& help) {
  return CLI::Validator(
      [expected, inside = std::move(inside)](std::string& text) -> std::string {
        const char* begin = text.c_str();
        char* end = nullptr;
        const double x = std::strtod(begin, &end);
        if (end == begin || *end != '\0' || !std::isfinite(x) || !inside(x))
          return fmt::format("expected {}, got '{}'", expected, text);
        return {};
      },
      help);
}

CLI::Validator finite_number() {
  return finite_number("a finite number", [](double) { return true; }, "FINITE");
}
CLI::Validator positive_number() {
  return finite_number("a value > 0", [](double x) { return x > 0.0; }, "POSITIVE");
}
CLI::Validator non_negative_number() {
  return finite_number("a value >= 0", [](double x) { return x >= 0.0; }, "NONNEGATIVE");
}

CLI::Validator whole_number(std::int64_t lo, std::int64_t hi) {
  return CLI::Validator(
      [lo, hi](std::string& text) -> std::string {
        const char* begin = text.c_str();
        char* end = nullptr;
        errno = 0;
        const long long n = std::strtoll(begin, &end, 10);
        if (end == begin || *end != '\0' || errno == ERANGE || n < lo || n > hi)
          return fmt::format("expected a whole number in [{}, {}], got '{}'", lo, hi, text);
        return {};
      },
      fmt::format("in [{}, {}]", lo, hi));
}

}  // namespace relayrig::cli
