// Atomic output files (see atomic_file.h): temporary file in the target's own
// folder (rename is only atomic within one file system), created with
// O_EXCL under a unique name so concurrent writers never share one, then
// renamed over the target.
#include "film/atomic_file.h"

#include <atomic>
#include <cerrno>
#include <cstring>
#include <random>
#include <stdexcept>
#include <utility>

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

namespace tof {

namespace {

std::string errno_text(int e) { return std::strerror(e); }

[[noreturn]] void fail(const std::string& path, const std::string& why) {
  throw std::runtime_error("cannot write " + path + ": " + why);
}

// "a/b/c.exr" -> ("a/b", "c.exr"); "c.exr" -> (".", "c.exr"); "/c" -> ("/", "c").
std::pair<std::string, std::string> split_path(const std::string& path) {
  const auto slash = path.find_last_of('/');
  if (slash == std::string::npos) return {".", path};
  std::string dir = slash == 0 ? std::string("/") : path.substr(0, slash);
  return {dir, path.substr(slash + 1)};
}

// Creates a new file next to `path` with a name nobody else uses (pid,
// process-wide counter, random bits, O_EXCL). Mode 0666 lets the umask decide
// the final permissions, as for a plain fopen(). Returns the fd, or -1 with
// *err set.
int create_temp(const std::string& path, std::string* temp, int* err) {
  static std::atomic<unsigned> counter{0};
  static thread_local std::mt19937_64 rng{std::random_device{}()};
  const auto [dir, base] = split_path(path);
  const std::string prefix = (dir == "/" ? std::string("/") : dir + "/") + "." + base + ".tmp-";
  for (int attempt = 0; attempt < 64; ++attempt) {
    char suffix[64];
    std::snprintf(suffix, sizeof suffix, "%ld-%u-%08llx", static_cast<long>(getpid()),
                  counter.fetch_add(1), static_cast<unsigned long long>(rng() & 0xffffffffu));
    std::string name = prefix + suffix;
    const int fd = ::open(name.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0666);
    if (fd >= 0) {
      *temp = std::move(name);
      return fd;
    }
    if (errno != EEXIST) {
      *err = errno;
      return -1;
    }
  }
  *err = EEXIST;
  return -1;
}

}  // namespace

bool can_write_file(const std::string& path, std::string* why) {
  auto no = [&](const std::string& reason) {
    if (why) *why = reason;
    return false;
  };
  if (path.empty()) return no("empty output path");
  if (path.back() == '/') return no(path + " is a folder, not a file name");
  struct stat st{};
  if (::stat(path.c_str(), &st) == 0 && S_ISDIR(st.st_mode))
    return no(path + " is a folder, not a file name");
  const std::string dir = split_path(path).first;
  if (::stat(dir.c_str(), &st) != 0)
    return no("output folder " + dir + " does not exist (" + errno_text(errno) + ")");
  if (!S_ISDIR(st.st_mode)) return no(dir + " is not a folder");
  // The only reliable test (ACLs, read-only mounts, root): make a file there.
  std::string probe;
  int err = 0;
  const int fd = create_temp(path, &probe, &err);
  if (fd < 0) return no("cannot create a file in " + dir + " (" + errno_text(err) + ")");
  ::close(fd);
  ::unlink(probe.c_str());
  if (why) why->clear();
  return true;
}

AtomicFile::AtomicFile(std::string path) : path_(std::move(path)) {
  if (path_.empty() || path_.back() == '/') fail(path_, "not a file name");
  int err = 0;
  const int fd = create_temp(path_, &temp_, &err);
  if (fd < 0) fail(path_, "cannot create a temporary file (" + errno_text(err) + ")");
  file_ = ::fdopen(fd, "wb");
  if (!file_) {
    err = errno;
    ::close(fd);
    ::unlink(temp_.c_str());
    fail(path_, "fdopen: " + errno_text(err));
  }
}

AtomicFile::~AtomicFile() {
  if (file_) std::fclose(file_);
  if (!committed_) ::unlink(temp_.c_str());
}

void AtomicFile::close_stream() {
  if (!file_) return;
  std::FILE* f = std::exchange(file_, nullptr);
  if (std::fclose(f) != 0) {
    const int err = errno;
    ::unlink(temp_.c_str());
    committed_ = true;  // nothing left to clean up
    fail(path_, "close: " + errno_text(err));
  }
}

void AtomicFile::commit() {
  if (committed_) fail(path_, "already committed");
  auto abort_with = [&](const std::string& why) {
    if (file_) std::fclose(std::exchange(file_, nullptr));
    ::unlink(temp_.c_str());
    committed_ = true;  // the temp file is gone; the destructor has nothing to do
    fail(path_, why);
  };
  if (file_) {
    // Data must be on disk before the rename makes it visible, or a crash
    // could leave an empty file under the final name.
    if (std::fflush(file_) != 0 || std::ferror(file_)) abort_with("write: " + errno_text(errno));
    if (::fsync(::fileno(file_)) != 0 && errno != EINVAL) abort_with("fsync: " + errno_text(errno));
    std::FILE* f = std::exchange(file_, nullptr);
    if (std::fclose(f) != 0) abort_with("close: " + errno_text(errno));
  } else {
    // Reopened and written by name (OpenEXR): sync through a fresh fd.
    const int fd = ::open(temp_.c_str(), O_RDONLY | O_CLOEXEC);
    if (fd < 0) abort_with("temporary file vanished: " + errno_text(errno));
    ::fsync(fd);
    ::close(fd);
  }
  if (std::rename(temp_.c_str(), path_.c_str()) != 0) abort_with("rename: " + errno_text(errno));
  committed_ = true;
}

void write_file_atomic(const std::string& path, const std::function<void(std::FILE*)>& body) {
  AtomicFile f(path);
  try {
    body(f.file());
  } catch (const std::exception& e) {
    // The destructor removes the temporary file.
    fail(path, e.what());
  }
  f.commit();
}

}  // namespace tof
