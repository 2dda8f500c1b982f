#include "rig/accept/junit.hpp"

#include <cstdio>
#include <sstream>

namespace relayrig::rig::accept {
namespace {

std::string seconds(double s) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3f", s);
  return buf;
}

}  // namespace

std::string xml_escape(std::string_view text) {
  std::string out;
  out.reserve(text.size());
  for (const char ch : text) {
    const auto c = static_cast<unsigned char>(ch);
    switch (ch) {
      case '&': out += "&amp;"; break;
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '"': out += "&quot;"; break;
      case '\'': out += "&apos;"; break;
      default:
        if (c < 0x20 && ch != '\t' && ch != '\n' && ch != '\r') out += "\xEF\xBF\xBD";
        else out += ch;
    }
  }
  return out;
}

std::string junit_xml(const suite_run& run, const junit_info& info) {
  const int tests = static_cast<int>(run.cases.size());
  const std::string counts = "tests=\"" + std::to_string(tests) + "\" failures=\"" + std::to_string(run.failed()) +
                             "\" errors=\"" + std::to_string(run.errors()) + "\" skipped=\"0\" time=\"" +
                             seconds(run.duration_s) + "\"";
  const std::string name = xml_escape(run.suite);
  std::ostringstream x;
  x << "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n";
  x << "<testsuites name=\"" << name << "\" " << counts << ">\n";
  x << "  <testsuite name=\"" << name << "\" " << counts << " timestamp=\"" << xml_escape(info.timestamp)
    << "\" hostname=\"" << xml_escape(info.hostname) << "\">\n";
  x << "    <properties>\n";
  x << "      <property name=\"firmware_id\" value=\"" << xml_escape(run.firmware_ids()) << "\"/>\n";
  if (!info.shard.empty()) x << "      <property name=\"shard\" value=\"" << xml_escape(info.shard) << "\"/>\n";
  x << "    </properties>\n";
  for (const auto& c : run.cases) {
    x << "    <testcase name=\"" << xml_escape(c.name) << "\" classname=\"" << name << "." << xml_escape(c.loop)
      << "\" time=\"" << seconds(c.duration_s) << "\"";
    const std::string measured = c.measured.to_json().dump();
    const std::string details = "rig " + c.rig_id + ", firmware " + c.firmware_id + ", gains " + c.gains.dump() +
                                (c.injected_faults.empty() ? "" : ", injected: " + c.injected_faults) +
                                "\nmeasured: " + measured;
    if (c.status == "passed") {
      x << ">\n";
    } else {
      const char* element = c.status == "failed" ? "failure" : "error";
      x << ">\n      <" << element << " message=\"" << xml_escape(c.reason) << "\" type=\""
        << (c.status == "failed" ? "criterion" : "rig") << "\">" << xml_escape(details) << "</" << element << ">\n";
    }
    x << "      <system-out>" << xml_escape(details) << "</system-out>\n";
    x << "    </testcase>\n";
  }
  x << "  </testsuite>\n</testsuites>\n";
  return x.str();
}

}  // namespace relayrig::rig::accept
