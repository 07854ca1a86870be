// Atomic output files: every film (EXR and text) is written to a uniquely
// named temporary file in the destination folder and renamed over the target
// only once it is complete, so a crash, a full disk or an exception never
// leaves a truncated image or half a data file behind, and readers see either
// the old file or the new one.
#pragma once

#include <condition_variable>
#include <cstddef>
#include <cstdio>
#include <functional>
#include <mutex>
#include <string>
#include <thread>

namespace tof {

// Checks, before a render starts, that `path` can be written: its folder
// exists, is a folder, the name fits NAME_MAX and the path PATH_MAX, and a
// probe file can be created and removed there; `path` itself must not be a
// folder. On false, *why (if given) says why.
bool can_write_file(const std::string& path, std::string* why);

// A temporary file next to `path`, opened for writing (a `path` that is a
// device or a FIFO is opened and written in place instead). commit() flushes,
// fsyncs, closes and renames it over `path`; the destructor removes the
// temporary file unless commit() succeeded. Not copyable. While it is
// written, a thread of its own fdatasyncs what start_writeback handed over,
// kSyncBlock at a time, so that commit's fsync has little left to wait for.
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
  // disk without waiting (Linux: sync_file_range), and once kSyncBlock more
  // has been handed over, asks the sync thread to fdatasync it (one sync in
  // flight at a time), so that commit()'s fsync waits only for the rest.
  // Writers call it after each large block.
  void start_writeback();
  // Bytes between background syncs. The final fsync waits about 1.1 ms a
  // MiB still unsynced plus a journal commit: the corner frame's 24 MB text
  // 29 ms without background syncs, 2-5 ms with one after most of it
  // (measured on a 2-core host; BENCHMARKS.md, "Text output and the final fsync").
  static constexpr std::size_t kSyncBlock = std::size_t(2) << 20;
  // Background syncs finished so far (for tests).
  int background_syncs() {
    std::lock_guard<std::mutex> lk(sync_m_);
    return syncs_done_;
  }
  // The block a writer hands to start_writeback: small, so that commit()'s
  // fsync waits for little (the corner frame's 24 MB text: fsync 37-47 ms
  // with 8 MiB blocks, the last block still dirty; BENCHMARKS.md, "Text output and the final fsync"), and
  // large enough that the write calls cost nothing.
  static constexpr std::size_t kWritebackBlock = std::size_t(1) << 20;
  // Closes the stdio stream but keeps the temporary file, for writers (like
  // OpenEXR) that reopen it by name; commit() then only renames.
  void close_stream();
  // Throws std::runtime_error with the path and reason; the temporary file is
  // removed on failure.
  void commit();

 private:
  void stop_syncer();  // joins the sync thread; its error, if any, stays in sync_errno_
  void sync_loop(int fd);
  std::string path_, temp_;
  std::FILE* file_ = nullptr;
  bool committed_ = false;
  bool in_place_ = false;  // a device or FIFO: written directly, never renamed or removed
  int slot_ = -1;          // in the signal handler's table of temporary files
  // The background sync: asked for by start_writeback, stopped by commit,
  // close_stream and the destructor. Its first error is kept for commit to
  // report (the kernel reports a write-back error to one sync of a file only).
  std::thread syncer_;
  std::mutex sync_m_;
  std::condition_variable sync_cv_;
  bool sync_wanted_ = false, sync_stop_ = false;
  int sync_errno_ = 0;
  int syncs_done_ = 0;
  long long synced_to_ = 0;  // the file offset handed to the last sync asked for
};

// SIGINT, SIGTERM and SIGHUP remove every temporary file of a live
// AtomicFile and exit with 128 + the signal (130, 143, 129). main() calls it.
void install_signal_cleanup();

// Writes `path` atomically with `body` filling the stream. If body throws or
// any write fails, the temporary file is removed, `path` is left as it was,
// and std::runtime_error (path and reason) is thrown.
void write_file_atomic(const std::string& path, const std::function<void(std::FILE*)>& body);

}  // namespace tof
