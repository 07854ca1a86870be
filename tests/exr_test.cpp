// Tests of host/film/exr_writer and host/film/atomic_file: exact float round
// trips through OpenEXR, free channel names, orientation, and atomicity (no
// temporary or partial file left behind on failure; replacement of an
// existing file).
#include "film/atomic_file.h"
#include "film/exr_writer.h"

#include "cli_support.h"

#include <doctest/doctest.h>

#include <ImfChannelList.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <iterator>
#include <limits>
#include <stdexcept>
#include <string>
#include <vector>

#include <dirent.h>
#include <sys/stat.h>
#include <unistd.h>

using namespace tof;

namespace {

// A fresh empty folder under $TMPDIR (or /tmp), removed with its files.
struct TempDir {
  std::string path;
  TempDir() {
    const char* t = std::getenv("TMPDIR");
    std::string tmpl = std::string(t && *t ? t : "/tmp") + "/tof_exr_test.XXXXXX";
    REQUIRE(::mkdtemp(tmpl.data()) != nullptr);
    path = tmpl;
  }
  ~TempDir() {
    for (const auto& f : files()) ::unlink((path + "/" + f).c_str());
    ::rmdir(path.c_str());
  }
  std::vector<std::string> files() const {
    std::vector<std::string> out;
    if (DIR* d = ::opendir(path.c_str())) {
      while (dirent* e = ::readdir(d)) {
        const std::string n = e->d_name;
        if (n != "." && n != "..") out.push_back(n);
      }
      ::closedir(d);
    }
    return out;
  }
  std::string operator/(const std::string& name) const { return path + "/" + name; }
};

using tof_test::slurp;

const ExrChannel* find(const ExrImage& img, const std::string& name) {
  for (const auto& c : img.channels)
    if (c.name == name) return &c;
  return nullptr;
}

}  // namespace

TEST_CASE("write_exr / read_exr round trip is exact, names and layout kept") {
  TempDir dir;
  const int w = 7, h = 5;
  std::vector<ExrChannel> ch = {{"R", {}}, {"G", {}}, {"B", {}}, {"L", {}}, {"band.17", {}}};
  for (std::size_t c = 0; c < ch.size(); ++c)
    for (int y = 0; y < h; ++y)
      for (int x = 0; x < w; ++x)
        ch[c].data.push_back(static_cast<float>(c) * 1000.0f + y * 10.0f + x + 0.1234567f);
  // Values a lossy or half-float path would not keep.
  ch[3].data[0] = 1e-30f;
  ch[3].data[1] = -3.4e38f;
  ch[3].data[2] = std::numeric_limits<float>::denorm_min();
  ch[3].data[3] = 65504.5f;
  const std::string p = dir / "img.exr";
  write_exr(p, w, h, ch);

  const ExrImage img = read_exr(p);
  CHECK(img.width == w);
  CHECK(img.height == h);
  REQUIRE(img.channels.size() == ch.size());
  for (const auto& c : ch) {
    CAPTURE(c.name);
    const ExrChannel* r = find(img, c.name);
    REQUIRE(r != nullptr);
    REQUIRE(r->data.size() == c.data.size());
    for (std::size_t i = 0; i < c.data.size(); ++i) CHECK(r->data[i] == c.data[i]);
  }
  // Row-major, y down: the value for (x=3, y=2) of "G" is 1000 + 20 + 3.
  CHECK(find(img, "G")->data[2 * w + 3] == 1023.1234567f);
  // Only the final file is in the folder.
  CHECK(dir.files() == std::vector<std::string>{"img.exr"});

  // The header says what the brief asked for: float channels, ZIP.
  Imf::InputFile f(p.c_str());
  CHECK(f.header().compression() == Imf::ZIP_COMPRESSION);
  for (auto it = f.header().channels().begin(); it != f.header().channels().end(); ++it)
    CHECK(it.channel().type == Imf::FLOAT);
  const Imath::Box2i dw = f.header().dataWindow();
  CHECK(dw.min.x == 0);
  CHECK(dw.min.y == 0);
  CHECK(dw.max.x == w - 1);
  CHECK(dw.max.y == h - 1);
}

TEST_CASE("write_exr replaces an existing file atomically") {
  TempDir dir;
  const std::string p = dir / "out.exr";
  write_exr(p, 2, 2, {{"Y", {1, 2, 3, 4}}});
  write_exr(p, 3, 1, {{"Y", {5, 6, 7}}, {"Z", {8, 9, 10}}});
  const ExrImage img = read_exr(p);
  CHECK(img.width == 3);
  CHECK(img.height == 1);
  REQUIRE(find(img, "Z") != nullptr);
  CHECK(find(img, "Z")->data == std::vector<float>{8, 9, 10});
  CHECK(dir.files() == std::vector<std::string>{"out.exr"});
}

TEST_CASE("write_exr failures leave nothing behind and name the path") {
  TempDir dir;
  const std::string p = dir / "bad.exr";
  auto message_of = [](auto&& fn) {
    try {
      fn();
    } catch (const std::runtime_error& e) {
      return std::string(e.what());
    }
    return std::string("<no exception>");
  };
  // Bad arguments.
  std::string m = message_of([&] { write_exr(p, 2, 2, {{"R", {1, 2, 3}}}); });
  CHECK(m.find(p) != std::string::npos);
  CHECK(m.find("expected 4") != std::string::npos);
  m = message_of([&] { write_exr(p, 1, 1, {{"R", {1}}, {"R", {2}}}); });
  CHECK(m.find("duplicate") != std::string::npos);
  m = message_of([&] { write_exr(p, 0, 1, {{"R", {}}}); });
  CHECK(m.find(p) != std::string::npos);
  m = message_of([&] { write_exr(p, 1, 1, {}); });
  CHECK(m.find("no channels") != std::string::npos);
  CHECK(dir.files().empty());

  // A folder that does not exist, and a "folder" that is a file.
  const std::string missing = dir / "no/such/folder/x.exr";
  m = message_of([&] { write_exr(missing, 1, 1, {{"R", {1}}}); });
  CHECK(m.find(missing) != std::string::npos);
  { std::ofstream(dir / "plain") << "x"; }
  const std::string under_file = dir / "plain/x.exr";
  m = message_of([&] { write_exr(under_file, 1, 1, {{"R", {1}}}); });
  CHECK(m.find(under_file) != std::string::npos);
  CHECK(dir.files() == std::vector<std::string>{"plain"});

  // A failing write over an existing file keeps the old file intact.
  const std::string keep = dir / "keep.exr";
  write_exr(keep, 1, 1, {{"R", {42}}});
  const std::string before = slurp(keep);
  CHECK_THROWS_AS(write_exr(keep, 1, 1, {{"R", {1, 2}}}), std::runtime_error);
  CHECK(slurp(keep) == before);

  // The target is a folder: rename fails after the data was written; the
  // temporary file must still be removed.
  REQUIRE(::mkdir((dir / "afolder.exr").c_str(), 0755) == 0);
  m = message_of([&] { write_exr(dir / "afolder.exr", 1, 1, {{"R", {1}}}); });
  CHECK(m.find("afolder.exr") != std::string::npos);
  auto files = dir.files();
  std::sort(files.begin(), files.end());
  CHECK(files == std::vector<std::string>{"afolder.exr", "keep.exr", "plain"});
  ::rmdir((dir / "afolder.exr").c_str());
}

TEST_CASE("read_exr of a missing or non-EXR file throws with the path") {
  TempDir dir;
  CHECK_THROWS_AS(read_exr(dir / "missing.exr"), std::runtime_error);
  { std::ofstream(dir / "text.exr") << "not an exr file"; }
  try {
    read_exr(dir / "text.exr");
    FAIL("no exception");
  } catch (const std::runtime_error& e) {
    CHECK(std::string(e.what()).find("text.exr") != std::string::npos);
  }
}

TEST_CASE("can_write_file") {
  TempDir dir;
  std::string why;
  CHECK(can_write_file(dir / "a.exr", &why));
  CHECK(why.empty());
  CHECK(dir.files().empty());  // the probe is gone
  CHECK_FALSE(can_write_file(dir / "missing/a.exr", &why));
  CHECK(why.find("does not exist") != std::string::npos);
  { std::ofstream(dir / "plain") << "x"; }
  CHECK_FALSE(can_write_file(dir / "plain/a.exr", &why));
  CHECK(why.find("not a folder") != std::string::npos);
  CHECK_FALSE(can_write_file(dir.path, &why));
  CHECK(why.find("is a folder") != std::string::npos);
  CHECK_FALSE(can_write_file("", nullptr));
  // An existing file may be overwritten.
  CHECK(can_write_file(dir / "plain", &why));
  // Permissions only bind non-root users.
  if (::geteuid() != 0) {
    const std::string ro = dir / "ro";
    REQUIRE(::mkdir(ro.c_str(), 0555) == 0);
    CHECK_FALSE(can_write_file(ro + "/a.exr", &why));
    ::rmdir(ro.c_str());
  }
}

TEST_CASE("write_file_atomic: body output lands, failures roll back") {
  TempDir dir;
  const std::string p = dir / "data.txt";
  write_file_atomic(p, [](std::FILE* f) { std::fputs("first\n", f); });
  CHECK(slurp(p) == "first\n");
  write_file_atomic(p, [](std::FILE* f) { std::fprintf(f, "second %d\n", 2); });
  CHECK(slurp(p) == "second 2\n");
  // A throwing body: old content stays, no temporary left, message has the path.
  try {
    write_file_atomic(p, [](std::FILE* f) {
      std::fputs("partial", f);
      throw std::runtime_error("boom");
    });
    FAIL("no exception");
  } catch (const std::runtime_error& e) {
    const std::string m = e.what();
    CHECK(m.find(p) != std::string::npos);
    CHECK(m.find("boom") != std::string::npos);
  }
  CHECK(slurp(p) == "second 2\n");
  CHECK(dir.files() == std::vector<std::string>{"data.txt"});
  // Unwritable target folder.
  CHECK_THROWS_AS(write_file_atomic(dir / "nope/x.txt", [](std::FILE*) {}), std::runtime_error);
  // An AtomicFile destroyed without commit() removes its temporary file.
  {
    AtomicFile f(dir / "never.txt");
    std::fputs("abandoned", f.file());
    CHECK(f.temp_path().find(dir.path) == 0);
  }  // destroyed without commit
  CHECK(dir.files() == std::vector<std::string>{"data.txt"});
}

TEST_CASE("AtomicFile: blocks synced in the background while written land whole") {
  TempDir dir;
  const std::string p = dir / "big.txt";
  const std::size_t block = AtomicFile::kWritebackBlock;
  std::string expect;
  {
    AtomicFile f(p);
    // Nine blocks, each of its own letter, handed over one by one as the
    // text writers do: at least one background sync (every kSyncBlock).
    for (int k = 0; k < 9; ++k) {
      const std::string b(block, char('a' + k));
      REQUIRE(std::fwrite(b.data(), 1, b.size(), f.file()) == b.size());
      expect += b;
      f.start_writeback();
    }
    std::fputs("tail\n", f.file());  // after the last block: only commit's fsync covers it
    expect += "tail\n";
    f.commit();
#ifdef __linux__
    CHECK(f.background_syncs() >= 1);
    CHECK(f.background_syncs() <= int(9 * block / AtomicFile::kSyncBlock));
#endif
  }
  CHECK(slurp(p) == expect);
  CHECK(dir.files() == std::vector<std::string>{"big.txt"});
  // Abandoned while a sync may be in flight: the temporary file goes, the
  // thread is joined, the old file stays.
  {
    AtomicFile f(p);
    for (int k = 0; k < 5; ++k) {
      const std::string b(block, 'z');
      std::fwrite(b.data(), 1, b.size(), f.file());
      f.start_writeback();
    }
  }
  CHECK(slurp(p) == expect);
  CHECK(dir.files() == std::vector<std::string>{"big.txt"});
}

TEST_CASE("AtomicFile: the new file gets umask-governed permissions, not 0600") {
  TempDir dir;
  const mode_t old = ::umask(022);
  write_file_atomic(dir / "perm.txt", [](std::FILE* f) { std::fputs("x", f); });
  ::umask(old);
  struct stat st{};
  REQUIRE(::stat((dir / "perm.txt").c_str(), &st) == 0);
  CHECK((st.st_mode & 0777) == 0644);
}
