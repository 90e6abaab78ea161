#include "teleintent/core/error.h"
#include "teleintent/core/signals.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>

namespace teleintent {

std::string read_problem(const std::string& path) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return std::strerror(errno);
  ::close(fd);
  return "";
}

std::string file_read_problem(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode)) return "a folder, not a file";
  return read_problem(path);
}

void check_output_path(const std::string& path) {
  struct stat st {};
  if (::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode))
    throw IoError(path + ": exists and is not a regular file (" +
                  (S_ISDIR(st.st_mode) ? "a folder" : "a device, pipe or socket") + "): refusing to replace it");
}

void check_output_creatable(const std::string& path) {
  check_output_path(path);
  const size_t slash = path.find_last_of('/');
  std::string dir = slash == std::string::npos ? "." : slash == 0 ? "/" : path.substr(0, slash);
  struct stat st {};
  while (::stat(dir.c_str(), &st) != 0 && (errno == ENOENT || errno == ENOTDIR)) {  // the nearest that exists
    const size_t up = dir.find_last_of('/');
    dir = up == std::string::npos ? "." : up == 0 ? "/" : dir.substr(0, up);
  }
  if (::stat(dir.c_str(), &st) != 0) throw IoError(path + ": cannot reach its folder " + dir + ": " + std::strerror(errno));
  if (!S_ISDIR(st.st_mode)) throw IoError(path + ": " + dir + " is a file, not a folder");
  if (::access(dir.c_str(), W_OK) != 0) throw IoError(path + ": its folder " + dir + " is not writable");
}

void check_output_writable(const std::string& path) {
  check_output_path(path);
  const size_t slash = path.find_last_of('/');
  const std::string dir = slash == std::string::npos ? "." : slash == 0 ? "/" : path.substr(0, slash);
  struct stat st {};
  if (::stat(dir.c_str(), &st) != 0 || !S_ISDIR(st.st_mode) || ::access(dir.c_str(), W_OK) != 0)
    throw IoError(path + ": its folder " + dir + " does not exist or is not writable");
}

void fsync_file(const std::string& path, const std::string& name) {
  const int fd = ::open(path.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw IoError(name + ": cannot open " + path + " for fsync: " + std::strerror(errno));
  const int rc = ::fsync(fd);
  const int err = errno;
  ::close(fd);
  if (rc != 0) throw IoError(name + ": fsync failed: " + std::strerror(err));
}

void fsync_folder(const std::string& dir) {
  const int fd = ::open(dir.empty() ? "." : dir.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) return;
  ::fsync(fd);
  ::close(fd);
}

void write_file_synced(const std::string& path, const std::string& contents, const std::string& name) {
  int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) throw IoError(name + ": cannot create temporary file: " + std::strerror(errno));
  size_t off = 0;
  while (off < contents.size()) {
    ssize_t n = ::write(fd, contents.data() + off, contents.size() - off);
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string msg = std::strerror(errno);
      ::close(fd);
      ::unlink(path.c_str());
      throw IoError(name + ": write failed: " + msg);
    }
    off += static_cast<size_t>(n);
  }
  if (::fsync(fd) != 0) {
    const std::string msg = std::strerror(errno);
    ::close(fd);
    ::unlink(path.c_str());
    throw IoError(name + ": fsync failed: " + msg);
  }
  if (::close(fd) != 0) {
    const std::string msg = std::strerror(errno);
    ::unlink(path.c_str());
    throw IoError(name + ": close failed: " + msg);
  }
}

void write_file_atomic(const std::string& path, const std::string& contents) {
  check_output_path(path);
  const std::string tmp = path + temp_suffix();
  const TempFileGuard guard(tmp);
  write_file_synced(tmp, contents, path);
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const std::string msg = std::strerror(errno);
    ::unlink(tmp.c_str());
    throw IoError(path + ": rename failed: " + msg);
  }
}

void copy_file_atomic(const std::string& from, const std::string& to) {
  const int fd = ::open(from.c_str(), O_RDONLY | O_CLOEXEC);
  if (fd < 0) throw IoError(from + ": cannot read: " + std::strerror(errno));
  std::string bytes;
  char buf[1 << 16];
  for (;;) {
    const ssize_t n = ::read(fd, buf, sizeof buf);
    if (n == 0) break;
    if (n < 0) {
      if (errno == EINTR) continue;
      const std::string msg = std::strerror(errno);
      ::close(fd);
      throw IoError(from + ": read failed: " + msg);
    }
    bytes.append(buf, size_t(n));
  }
  ::close(fd);
  write_file_atomic(to, bytes);
}

}  // namespace teleintent
