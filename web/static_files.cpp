#include "web/static_files.hpp"

#include <array>
#include <cstdlib>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <system_error>
#include <utility>

#ifndef RELAYRIG_WEB_STAGED_STATIC_DIR
#define RELAYRIG_WEB_STAGED_STATIC_DIR ""
#endif

namespace relayrig::web {

std::string mime_type_for(std::string_view file_name) {
  static constexpr std::array<std::pair<std::string_view, std::string_view>, 16> types{{
      {".html", "text/html; charset=utf-8"},
      {".htm", "text/html; charset=utf-8"},
      {".css", "text/css; charset=utf-8"},
      {".js", "text/javascript; charset=utf-8"},
      {".mjs", "text/javascript; charset=utf-8"},
      {".json", "application/json"},
      {".map", "application/json"},
      {".svg", "image/svg+xml"},
      {".png", "image/png"},
      {".jpg", "image/jpeg"},
      {".jpeg", "image/jpeg"},
      {".ico", "image/vnd.microsoft.icon"},
      {".txt", "text/plain; charset=utf-8"},
      {".woff2", "font/woff2"},
      {".wasm", "application/wasm"},
      {".csv", "text/csv; charset=utf-8"},
  }};
  const std::size_t dot = file_name.rfind('.');
  if (dot != std::string_view::npos) {
    std::string ext(file_name.substr(dot));
    for (char& c : ext) c = static_cast<char>(c >= 'A' && c <= 'Z' ? c - 'A' + 'a' : c);
    for (const auto& [suffix, type] : types) {
      if (ext == suffix) return std::string(type);
    }
  }
  return "application/octet-stream";
}

std::optional<std::filesystem::path> resolve_static_file(const std::filesystem::path& root,
                                                         std::string_view decoded_path) {
  namespace fs = std::filesystem;
  if (decoded_path.empty() || decoded_path.front() != '/') return std::nullopt;
  std::string relative(decoded_path.substr(1));
  if (relative.empty() || relative.back() == '/') relative += "index.html";
  std::error_code ec;
  const fs::path canonical_root = fs::canonical(root, ec);
  if (ec) return std::nullopt;
  const fs::path candidate = fs::canonical(canonical_root / fs::path(relative), ec);
  if (ec) return std::nullopt;
  // Inside the root: the root's components are a prefix of the candidate's.
  auto r = canonical_root.begin();
  auto c = candidate.begin();
  for (; r != canonical_root.end(); ++r, ++c) {
    if (c == candidate.end() || *r != *c) return std::nullopt;
  }
  if (!fs::is_regular_file(candidate, ec) || ec) return std::nullopt;
  return candidate;
}

std::string read_whole_file(const std::filesystem::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw std::runtime_error("cannot open " + file.string());
  std::ostringstream content;
  content << in.rdbuf();
  if (in.bad()) throw std::runtime_error("cannot read " + file.string());
  return std::move(content).str();
}

std::string default_static_dir() {
  if (const char* env = std::getenv("RELAYRIG_WEB_STATIC_DIR"); env != nullptr && *env != '\0') return env;
  return RELAYRIG_WEB_STAGED_STATIC_DIR;
}

}  // namespace relayrig::web
