// What a text film's final fsync waits for (BENCHMARKS.md, "Text output and the final fsync"): 24
// MiB written in 1 MiB blocks, each handed to write-back with
// sync_file_range as AtomicFile::start_writeback does, 20 ms apart (a
// render's pace), with one fdatasync after block AT (0: none), then the final
// fsync, timed. Not a test, not built by CMake:
//   gcc -O2 bench/fsync_bench.c -o /tmp/fsync_bench
//   for at in 0 4 12 16 20 22 23; do /tmp/fsync_bench $at /tmp/fsync_bench.out; done
#define _GNU_SOURCE
#include <fcntl.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <unistd.h>

static double now(void) {
  struct timespec t;
  clock_gettime(CLOCK_MONOTONIC, &t);
  return t.tv_sec + t.tv_nsec * 1e-9;
}

int main(int argc, char** argv) {
  if (argc != 3) {
    fprintf(stderr, "usage: %s AT FILE\n", argv[0]);
    return 2;
  }
  const int at = atoi(argv[1]);
  const size_t block = (size_t)1 << 20;
  char* b = malloc(block);
  memset(b, '7', block);
  unlink(argv[2]);  // a fresh output, as the benchmark's
  int fd = open(argv[2], O_WRONLY | O_CREAT | O_TRUNC, 0644);
  if (fd < 0) {
    perror(argv[2]);
    return 1;
  }
  double early = 0.0;
  for (int i = 0; i < 24; ++i) {
    if (write(fd, b, block) != (ssize_t)block) {
      perror("write");
      return 1;
    }
    sync_file_range(fd, 0, 0, SYNC_FILE_RANGE_WRITE);
    if (i + 1 == at) {
      const double t = now();
      fdatasync(fd);
      early = now() - t;
    }
    usleep(20000);
  }
  const double t = now();
  fsync(fd);
  const double final_fsync = now() - t;
  close(fd);
  printf("fdatasync after %d MiB: %.1f ms, final fsync %.1f ms\n", at, early * 1e3, final_fsync * 1e3);
  free(b);
  return 0;
}
