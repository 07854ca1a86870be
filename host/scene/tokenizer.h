// Splits pbrt scene text into tokens: quoted strings, bare words (directives,
// numbers, v4-style bare booleans) and brackets, each with its file:line:col.
// Comments (# to end of line) and whitespace are skipped. Private to host/scene/
// but exposed so the tests can check token locations directly.
#pragma once

#include "scene/scene.h"

#include <memory>
#include <string>

namespace tof::scene_detail {

struct Token {
  enum class Kind { End, String, Word, LBracket, RBracket };
  Kind kind = Kind::End;
  std::string text;  // strings: unescaped contents without the quotes
  SourceLoc loc;
};

class Tokenizer {
 public:
  Tokenizer(std::string text, std::shared_ptr<const std::string> file);

  // Throws SceneError for an unterminated string (at its opening quote).
  Token next();
  const Token& peek();
  // Where the text ends: the place End tokens report.
  SourceLoc end_loc() const { return make_loc(end_line_, end_col_); }
  const std::shared_ptr<const std::string>& file() const { return file_; }

 private:
  Token scan();
  SourceLoc make_loc(int line, int col) const;
  void advance();  // one byte, keeping line/col

  std::string text_;
  std::shared_ptr<const std::string> file_;
  size_t pos_ = 0;
  int line_ = 1, col_ = 1;
  int end_line_ = 1, end_col_ = 1;
  bool have_peek_ = false;
  Token peeked_;
};

// A string for an error message: quoted, control bytes escaped, long ones cut.
std::string qstr(const std::string& s);

}  // namespace tof::scene_detail
