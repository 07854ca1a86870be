#include "film/text_format.h"

namespace tof {

std::string format_g9(double v) {
  char b[TextBuffer::kMaxNumber];
  return std::string(b, TextBuffer::format_g9(b, v));
}

}  // namespace tof
