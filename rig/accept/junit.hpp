#pragma once
// JUnit XML of an acceptance run, as CI servers read it (Jenkins, GitLab,
// GitHub's test reporters): one <testsuites> root whose tests, failures and
// errors count its cases, one <testsuite> of the suite, one <testcase> per case
// run; a failed case's <failure message="..."> names each criterion, the
// measured value and the limit ("overshoot 63.2 % > 25 %"), an error's <error>
// what kept the case from running; the measured figures go in the element's
// text and in <system-out>. Not real-time.
#include <string>
#include <string_view>

#include "rig/accept/runner.hpp"

namespace relayrig::rig::accept {

// Escapes &, <, >, " and ' for text and attribute values; control characters
// XML 1.0 cannot carry (below 0x20 but tab, LF, CR) become U+FFFD.
std::string xml_escape(std::string_view text);

struct junit_info {
  std::string hostname;
  std::string timestamp;  // ISO 8601, the run's start
  std::string shard;      // "I/N" or ""
};

std::string junit_xml(const suite_run& run, const junit_info& info);

}  // namespace relayrig::rig::accept
