#include "secrets/private_file.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

namespace relayrig::secrets {

std::string read_private_file(const std::string& path) {
  // O_NONBLOCK: a FIFO put in the key's place does not hang the open (a regular file ignores it).
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC | O_NONBLOCK);
  if (fd < 0) throw private_file_error(std::string("cannot read it (") + std::strerror(errno) + ")");
  struct closer {
    int fd;
    ~closer() { ::close(fd); }
  } closed{fd};
  struct stat st {};
  if (::fstat(fd, &st) != 0) throw private_file_error(std::string("cannot read it (") + std::strerror(errno) + ")");
  if (!S_ISREG(st.st_mode)) throw private_file_error("expected a regular file");
  if ((st.st_mode & 077) != 0) {
    char mode[8];
    std::snprintf(mode, sizeof mode, "%04o", static_cast<unsigned>(st.st_mode & 07777));
    throw private_file_error(std::string("readable or writable by group or others (mode ") + mode +
                             "): expected mode 0600 (chmod 600 '" + path + "')");
  }
  if (st.st_uid != ::geteuid() && st.st_uid != 0)
    throw private_file_error("owned by uid " + std::to_string(st.st_uid) + ": expected a file of this user (uid " +
                             std::to_string(::geteuid()) + ") or of root");
  if (st.st_size > kMaxPrivateFileBytes)
    throw private_file_error("larger than " + std::to_string(kMaxPrivateFileBytes) + " bytes (" +
                             std::to_string(st.st_size) + "): expected a key or a tokens file");
  // Read into its final place: no copy of the secret is left behind in a buffer or a reallocation.
  std::string text(static_cast<std::size_t>(st.st_size), '\0');
  std::size_t got = 0;
  while (got < text.size()) {
    const ssize_t n = ::read(fd, text.data() + got, text.size() - got);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) throw private_file_error(std::string("cannot read it (") + std::strerror(errno) + ")");
    if (n == 0) break;
    got += static_cast<std::size_t>(n);
  }
  text.resize(got);
  return text;
}

}  // namespace relayrig::secrets
