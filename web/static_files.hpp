// Static files for the dashboard: MIME types and a lookup that cannot leave the root.
#pragma once

#include <filesystem>
#include <optional>
#include <string>
#include <string_view>

namespace relayrig::web {

// "text/html; charset=utf-8" for ".html", ... ; "application/octet-stream" if unknown.
std::string mime_type_for(std::string_view file_name);

// Maps a decoded, is_safe_static_path()-checked request path to a regular file under
// `root` ("/" and paths ending in '/' → index.html). The result is canonical and
// inside canonical(root), so a symlink cannot lead out. Nothing if there is no such file.
std::optional<std::filesystem::path> resolve_static_file(const std::filesystem::path& root,
                                                         std::string_view decoded_path);

// The whole file; throws std::runtime_error naming the file on failure.
std::string read_whole_file(const std::filesystem::path& file);

// Where the build staged the dashboard (web/static plus the npm dist files under
// vendor/): $RELAYRIG_WEB_STATIC_DIR if set, else the build tree's copy.
std::string default_static_dir();

}  // namespace relayrig::web
