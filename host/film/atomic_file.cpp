// Atomic output files (see atomic_file.h): temporary file in the target's own
// folder (rename is only atomic within one file system), created with
// O_EXCL under a unique name so concurrent writers never share one, then
// renamed over the target.
#include "film/atomic_file.h"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cstring>
#include <random>
#include <stdexcept>
#include <system_error>
#include <utility>

#include <fcntl.h>
#include <limits.h>
#include <signal.h>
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
  // A name of up to 255 bytes (NAME_MAX) must stay valid: "." + base +
  // ".tmp-" + a suffix of at most 40 bytes would pass it, so a long base is
  // cut (the suffix alone keeps the name unique).
  constexpr std::size_t kNameMax = 255, kSuffixMax = 40;
  const std::string short_base = base.substr(0, std::min(base.size(), kNameMax - 6 - kSuffixMax));
  const std::string prefix = (dir == "/" ? std::string("/") : dir + "/") + "." + short_base + ".tmp-";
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

// Temporary files that exist now, for the signal handler: fixed slots of
// plain chars, since a handler may only call async-signal-safe functions
// (unlink, _exit) and must not allocate or lock.
constexpr int kSlots = 16;
constexpr std::size_t kSlotBytes = 4096;
char g_temp_names[kSlots][kSlotBytes];
std::atomic<bool> g_temp_used[kSlots];

int register_temp(const std::string& name) {
  if (name.size() >= kSlotBytes) return -1;
  for (int i = 0; i < kSlots; ++i) {
    bool expected = false;
    if (g_temp_used[i].load() || !g_temp_used[i].compare_exchange_strong(expected, true)) continue;
    // The handler skips a slot whose first byte is 0, so that byte is
    // written last, once the rest of the name is in place.
    std::memcpy(g_temp_names[i] + 1, name.c_str() + 1, name.size());
    std::atomic_signal_fence(std::memory_order_release);
    g_temp_names[i][0] = name[0];
    return i;
  }
  return -1;
}

void unregister_temp(int slot) {
  if (slot < 0) return;
  g_temp_names[slot][0] = '\0';
  g_temp_used[slot].store(false);
}

extern "C" void remove_temps_and_exit(int sig) {
  for (int i = 0; i < kSlots; ++i)
    if (g_temp_used[i].load() && g_temp_names[i][0] != '\0') ::unlink(g_temp_names[i]);
  ::_exit(128 + sig);
}

// The target exists and is not a regular file (a device, a FIFO, a socket):
// written in place, since a rename would replace /dev/null with a file.
bool is_special(const std::string& path) {
  struct stat st{};
  return ::stat(path.c_str(), &st) == 0 && !S_ISREG(st.st_mode) && !S_ISDIR(st.st_mode);
}

}  // namespace

void install_signal_cleanup() {
  struct sigaction sa{};
  sa.sa_handler = remove_temps_and_exit;
  sigemptyset(&sa.sa_mask);
  for (int sig : {SIGINT, SIGTERM, SIGHUP}) ::sigaction(sig, &sa, nullptr);
}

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
  if (is_special(path)) {
    if (::access(path.c_str(), W_OK) != 0) return no("cannot write " + path + " (" + errno_text(errno) + ")");
    if (why) why->clear();
    return true;
  }
  const auto [dir, base] = split_path(path);
  if (::stat(dir.c_str(), &st) != 0)
    return no("output folder " + dir + " does not exist (" + errno_text(errno) + ")");
  if (!S_ISDIR(st.st_mode)) return no(dir + " is not a folder");
  // The name itself: the probe below is made under a shortened name, so a
  // name past NAME_MAX would only fail at the final rename, after the render.
  long name_max = ::pathconf(dir.c_str(), _PC_NAME_MAX);
  if (name_max <= 0) name_max = NAME_MAX;
  if (base.size() > std::size_t(name_max))
    return no("the file name is " + std::to_string(base.size()) + " bytes long; the file system of " + dir +
              " allows " + std::to_string(name_max) + " (File name too long)");
  long path_max = ::pathconf(dir.c_str(), _PC_PATH_MAX);
  if (path_max <= 0) path_max = PATH_MAX;
  if (path.size() >= std::size_t(path_max))
    return no("the path is " + std::to_string(path.size()) + " bytes long; at most " + std::to_string(path_max - 1) +
              " are allowed (File name too long)");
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
  if (is_special(path_)) {
    // Written in place; a FIFO's open waits for its reader.
    in_place_ = true;
    temp_ = path_;
    file_ = std::fopen(path_.c_str(), "wb");
    if (!file_) fail(path_, errno_text(errno));
    return;
  }
  int err = 0;
  const int fd = create_temp(path_, &temp_, &err);
  if (fd < 0) fail(path_, "cannot create a temporary file (" + errno_text(err) + ")");
  slot_ = register_temp(temp_);
  file_ = ::fdopen(fd, "wb");
  if (!file_) {
    err = errno;
    ::close(fd);
    ::unlink(temp_.c_str());
    unregister_temp(std::exchange(slot_, -1));
    fail(path_, "fdopen: " + errno_text(err));
  }
}

AtomicFile::~AtomicFile() {
  stop_syncer();
  if (file_) std::fclose(file_);
  if (!committed_ && !in_place_) ::unlink(temp_.c_str());
  unregister_temp(slot_);
}

void AtomicFile::stop_syncer() {
  if (!syncer_.joinable()) return;
  {
    std::lock_guard<std::mutex> lk(sync_m_);
    sync_stop_ = true;
  }
  sync_cv_.notify_one();
  syncer_.join();
}

void AtomicFile::sync_loop(int fd) {
  std::unique_lock<std::mutex> lk(sync_m_);
  for (;;) {
    sync_cv_.wait(lk, [this] { return sync_wanted_ || sync_stop_; });
    if (!sync_wanted_) return;  // stopped with nothing asked for (a sync asked for is done first)
    sync_wanted_ = false;
    lk.unlock();
    const int r = ::fdatasync(fd);
    const int err = r != 0 ? errno : 0;
    lk.lock();
    if (err != 0 && err != EINVAL && sync_errno_ == 0) sync_errno_ = err;
    ++syncs_done_;
  }
}

void AtomicFile::close_stream() {
  stop_syncer();
  if (!file_) return;
  std::FILE* f = std::exchange(file_, nullptr);
  if (std::fclose(f) != 0) {
    const int err = errno;
    if (!in_place_) ::unlink(temp_.c_str());
    committed_ = true;  // nothing left to clean up
    fail(path_, "close: " + errno_text(err));
  }
}

void AtomicFile::commit() {
  if (committed_) fail(path_, "already committed");
  if (in_place_) {
    committed_ = true;
    if (file_) {
      std::FILE* f = std::exchange(file_, nullptr);
      const bool bad = std::fflush(f) != 0 || std::ferror(f);
      const int err = errno;
      if (std::fclose(f) != 0 || bad) fail(path_, "write: " + errno_text(bad ? err : errno));
    }
    return;
  }
  auto abort_with = [&](const std::string& why) {
    if (file_) std::fclose(std::exchange(file_, nullptr));
    ::unlink(temp_.c_str());
    unregister_temp(std::exchange(slot_, -1));
    committed_ = true;  // the temp file is gone; the destructor has nothing to do
    fail(path_, why);
  };
  stop_syncer();
  if (sync_errno_ != 0) abort_with("fsync: " + errno_text(sync_errno_));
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
  unregister_temp(std::exchange(slot_, -1));
}

void AtomicFile::start_writeback() {
  if (!file_ || in_place_ || std::fflush(file_) != 0) return;  // a write error shows at commit
#ifdef __linux__
  // Measured (BENCHMARKS.md, "Text output and the final fsync"): the corner frame's 24 MB text took
  // 0.23 s in commit's fsync when all of it was still dirty at the end.
  const int fd = ::fileno(file_);
  ::sync_file_range(fd, 0, 0, SYNC_FILE_RANGE_WRITE);
  // Every kSyncBlock, a sync on the sync thread while rendering goes on: the
  // blocks' allocation is committed to the journal and their data waited for
  // there, not in commit's fsync (29 -> 2-5 ms at the end of the corner
  // frame, BENCHMARKS.md, "Text output and the final fsync").
  const long long at = ::lseek(fd, 0, SEEK_CUR);
  if (at < 0 || at - synced_to_ < static_cast<long long>(kSyncBlock)) return;
  synced_to_ = at;
  {
    std::lock_guard<std::mutex> lk(sync_m_);
    sync_wanted_ = true;
  }
  if (syncer_.joinable()) {
    sync_cv_.notify_one();
    return;
  }
  try {
    syncer_ = std::thread([this, fd] { sync_loop(fd); });
  } catch (const std::system_error&) {
    // No thread to be had: commit's fsync does it all, as before.
  }
#endif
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
