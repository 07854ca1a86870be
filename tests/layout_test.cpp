// Every struct the host and the kernels share (kernels/shared/layout.h) has
// the same layout on the OpenCL CPU device as on the host: a probe kernel
// (kernels/tests/layout_probe.cl) reports the device compiler's sizeof and
// offsetof of each field, which must equal the host's and the layout each
// header states (TOF_LAYOUT_<name>; the compilers also check it statically).
#include <doctest/doctest.h>

#include <cstdint>
#include <string>
#include <vector>

#include "cl/runtime.h"
#include "shared/layout.h"

namespace {

struct Entry {
  std::string what;
  std::uint32_t host, stated;
};

#define TOF_HOST_SIZE(type, bytes) e.push_back({"sizeof(" #type ")", std::uint32_t(sizeof(type)), bytes});
#define TOF_HOST_OFFSET(type, field, bytes) \
  e.push_back({#type "." #field, std::uint32_t(TOF_OFFSETOF(type, field)), bytes});
#define TOF_HOST_STRUCT(type) TOF_LAYOUT_##type(TOF_HOST_SIZE, TOF_HOST_OFFSET)

std::vector<Entry> host_layout() {
  std::vector<Entry> e;
  TOF_SHARED_STRUCTS(TOF_HOST_STRUCT)
  return e;
}

}  // namespace

TEST_CASE("layout: the device's sizeof/offsetof of every shared struct equal the host's") {
  const std::vector<Entry> host = host_layout();
  tof::cl::Context ctx(tof::cl::select_device("cpu"));
  tof::cl::Program prog = ctx.build("tests/layout_probe.cl", {});
  const std::size_t n = host.size() + 1;
  auto out = ctx.alloc(n * sizeof(std::uint32_t));
  cl_kernel k = prog.kernel("layout_probe");
  tof::cl::set_args(k, "layout_probe", out);
  ctx.launch(k, 1);
  ctx.finish();
  const auto got = ctx.download<std::uint32_t>(out, n);
  REQUIRE(got[0] == host.size());
  CHECK(host.size() > 100);  // 14 structs, every field
  for (std::size_t i = 0; i < host.size(); ++i) {
    CAPTURE(host[i].what);
    CHECK(host[i].host == host[i].stated);
    CHECK(got[i + 1] == host[i].host);
  }
}
