// Atomic output files: every film (EXR and text) is written to a uniquely
// named temporary file in the destination folder and renamed over the target
// only once it is complete, so a crash, a full disk or an exception never
// leaves a truncated image or half a data file behind, and readers see either
// the old file or the new one.
#pragma once

#include <cstddef>
#include <cstdio>
#include <functional>
#include <string>

namespace tof {

// Checks, before a render starts, that `path` can be written: its folder
// exists, is a folder, and a probe file can be created and removed there;
// `path` itself must not be a folder. On false, *why (if given) says why.
bool can_write_file(const std::string& path, std::string* why);

// A temporary file next to `path`, opened for writing (a `path` that is a
// device or a FIFO is opened and written in place instead). commit() flushes,
// fsyncs, closes and renames it over `path`; the destructor removes the
// temporary file unless commit() succeeded. Not copyable.
class AtomicFile {
 public:
  // Throws std::runtime_error("cannot write <path>: <reason>") if the
  // temporary file cannot be created.
  explicit AtomicFile(std::string path);
  ~AtomicFile();
  AtomicFile(const AtomicFile&) = delete;
  AtomicFile& operator=(const AtomicFile&) = delete;

  std::FILE* file() { return file_; }
  const std::string& path() const { return path_; }
  const std::string& temp_path() const { return temp_; }

  // Hands what was written so far to the kernel and starts writing it to
  // disk without waiting (Linux: sync_file_range), so that commit()'s fsync
  // waits only for the rest. Writers call it after each large block.
  void start_writeback();
  // The block a writer hands to start_writeback: small, so that commit()'s
  // fsync waits for little (the corner frame's 24 MB text: fsync 37-47 ms
  // with 8 MiB blocks, the last block still dirty; see BENCHMARKS.md), and
  // large enough that the write calls cost nothing.
  static constexpr std::size_t kWritebackBlock = std::size_t(1) << 20;
  // Closes the stdio stream but keeps the temporary file, for writers (like
  // OpenEXR) that reopen it by name; commit() then only renames.
  void close_stream();
  // Throws std::runtime_error with the path and reason; the temporary file is
  // removed on failure.
  void commit();

 private:
  std::string path_, temp_;
  std::FILE* file_ = nullptr;
  bool committed_ = false;
  bool in_place_ = false;  // a device or FIFO: written directly, never renamed or removed
  int slot_ = -1;          // in the signal handler's table of temporary files
};

// SIGINT, SIGTERM and SIGHUP remove every temporary file of a live
// AtomicFile and exit with 128 + the signal (130, 143, 129). main() calls it.
void install_signal_cleanup();

// Writes `path` atomically with `body` filling the stream. If body throws or
// any write fails, the temporary file is removed, `path` is left as it was,
// and std::runtime_error (path and reason) is thrown.
void write_file_atomic(const std::string& path, const std::function<void(std::FILE*)>& body);

}  // namespace tof
