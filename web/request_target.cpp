#include "web/request_target.hpp"

#include <stdexcept>

namespace relayrig::web {
namespace {

int hex_value(char c) {
  if (c >= '0' && c <= '9') return c - '0';
  if (c >= 'a' && c <= 'f') return c - 'a' + 10;
  if (c >= 'A' && c <= 'F') return c - 'A' + 10;
  return -1;
}

// Quotes a user-supplied value for an error message, cut to a legible length.
std::string quoted(std::string_view text) {
  constexpr std::size_t max_shown = 80;
  std::string out = "'";
  out += text.substr(0, max_shown);
  if (text.size() > max_shown) out += "...";
  out += "'";
  return out;
}

}  // namespace

std::optional<std::string> percent_decode(std::string_view text, bool plus_is_space) {
  std::string out;
  out.reserve(text.size());
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (c == '%') {
      if (i + 2 >= text.size()) return std::nullopt;  // needs two hex digits after '%'
      const int hi = hex_value(text[i + 1]);
      const int lo = hex_value(text[i + 2]);
      if (hi < 0 || lo < 0) return std::nullopt;
      const char decoded = static_cast<char>(hi * 16 + lo);
      if (decoded == '\0') return std::nullopt;
      out += decoded;
      i += 2;
    } else if (c == '+' && plus_is_space) {
      out += ' ';
    } else {
      out += c;
    }
  }
  return out;
}

request_target parse_request_target(std::string_view target) {
  if (target.empty() || target.front() != '/') {
    throw std::invalid_argument("path: expected an absolute path starting with '/', got " + quoted(target));
  }
  const std::size_t question = target.find('?');
  const std::string_view raw_path = target.substr(0, question);
  request_target out;
  auto path = percent_decode(raw_path, false);
  if (!path) throw std::invalid_argument("path: expected valid percent escapes (%XX, not NUL), got " + quoted(raw_path));
  out.path = std::move(*path);
  if (question == std::string_view::npos) return out;

  std::string_view rest = target.substr(question + 1);
  while (!rest.empty()) {
    const std::size_t amp = rest.find('&');
    const std::string_view pair = rest.substr(0, amp);
    rest = amp == std::string_view::npos ? std::string_view{} : rest.substr(amp + 1);
    if (pair.empty()) continue;
    const std::size_t eq = pair.find('=');
    auto key = percent_decode(pair.substr(0, eq), true);
    auto value = percent_decode(eq == std::string_view::npos ? std::string_view{} : pair.substr(eq + 1), true);
    if (!key || !value) {
      throw std::invalid_argument("query: expected valid percent escapes (%XX, not NUL), got " + quoted(pair));
    }
    out.query[std::move(*key)] = std::move(*value);
  }
  return out;
}

bool is_safe_static_path(std::string_view path) {
  if (path.empty() || path.front() != '/') return false;
  for (const char c : path) {
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || u == 0x7f || c == '\\' || c == ':') return false;
  }
  // Walk the segments between slashes: "." and ".." are refused, and so is "//"
  // (it would make an absolute path of the rest under some joins).
  std::size_t start = 1;
  while (start <= path.size()) {
    const std::size_t slash = path.find('/', start);
    const std::size_t end = slash == std::string_view::npos ? path.size() : slash;
    const std::string_view segment = path.substr(start, end - start);
    if (segment == "." || segment == "..") return false;
    if (segment.empty() && slash != std::string_view::npos) return false;
    if (slash == std::string_view::npos) break;
    start = slash + 1;
  }
  return true;
}

}  // namespace relayrig::web
