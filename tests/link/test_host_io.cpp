// This host's side of the link (posix_io.hpp): the bus URL and the serial options are checked, and
// every refusal names the option and the value.
#include <gtest/gtest.h>

#include <stdexcept>

#include "firmware/link/posix_io.hpp"

namespace relayrig::fwlink {
namespace {

TEST(UdpmUrl, ReadsGroupPortAndTtlAsLiblcmDoes) {
  const auto a = parse_udpm_url("udpm://239.255.76.67:7667?ttl=0");
  EXPECT_EQ(a.group, "239.255.76.67");
  EXPECT_EQ(a.port, 7667);
  EXPECT_EQ(a.ttl, 0);
  const auto b = parse_udpm_url("udpm://239.1.2.3:9000?ttl=1&recv_buf_size=2097152");
  EXPECT_EQ(b.group, "239.1.2.3");
  EXPECT_EQ(b.port, 9000);
  EXPECT_EQ(b.ttl, 1);
  const auto c = parse_udpm_url("udpm://");  // liblcm's defaults
  EXPECT_EQ(c.group, "239.255.76.67");
  EXPECT_EQ(c.port, 7667);
}

void expect_refused(const std::string& url, const std::string& what) {
  try {
    parse_udpm_url(url);
    ADD_FAILURE() << url << " was accepted";
  } catch (const std::invalid_argument& e) {
    const std::string m = e.what();
    EXPECT_EQ(m.rfind("--lcm-url: ", 0), 0u) << m;
    EXPECT_NE(m.find(what), std::string::npos) << m;
    EXPECT_NE(m.find("'" + url + "'"), std::string::npos) << m;  // the value, quoted
  }
}

TEST(UdpmUrl, RefusesWhatIsNotAMulticastUdpmUrlNamingTheFlagAndTheValue) {
  expect_refused("memq://", "provider");
  expect_refused("udpm://10.0.0.1:7667", "multicast");
  expect_refused("udpm://239.255.76.67:0", "port");
  expect_refused("udpm://239.255.76.67:70000", "port");
  expect_refused("udpm://239.255.76.67:76x7", "port");
  expect_refused("udpm://239.255.76.67:7667?ttl=256", "ttl");
  expect_refused("udpm://239.255.76.67:7667?ttl=", "ttl");
  expect_refused("udpm://239.255.76.67:7667?loopback=1", "options");
}

TEST(SerialPort, RefusesAnUnknownBaudRateAndAMissingDeviceNamingThem) {
  try {
    serial_port p("/dev/null", 123456);
    ADD_FAILURE() << "baud accepted";
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find("--baud: expected"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("123456"), std::string::npos) << e.what();
  }
  try {
    serial_port p("/dev/no-such-uart", 115200);
    ADD_FAILURE() << "missing device accepted";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("--serial: cannot open '/dev/no-such-uart'"), std::string::npos) << e.what();
  }
  try {
    serial_port p("/dev/null", 115200);  // opens, but is no terminal
    ADD_FAILURE() << "/dev/null accepted as a serial line";
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("not a serial line"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace relayrig::fwlink
