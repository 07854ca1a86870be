// The pbrt tokenizer (see tokenizer.h). Works on bytes: anything that is not
// whitespace, a quote, a bracket or '#' belongs to a bare word, so every byte
// sequence yields tokens or one SceneError and never more than a linear scan.
#include "scene/tokenizer.h"

#include <cstdio>

namespace tof::scene_detail {

namespace {
bool is_space(unsigned char c) { return c == ' ' || c == '\t' || c == '\n' || c == '\r' || c == '\f' || c == '\v'; }
bool is_word_end(unsigned char c) { return is_space(c) || c == '"' || c == '[' || c == ']' || c == '#'; }
}  // namespace

Tokenizer::Tokenizer(std::string text, std::shared_ptr<const std::string> file)
    : text_(std::move(text)), file_(std::move(file)) {
  // The end location is computed once so End tokens and "missing WorldEnd"
  // errors agree: the position just after the last byte.
  for (char c : text_) {
    if (c == '\n') { ++end_line_; end_col_ = 1; } else { ++end_col_; }
  }
}

SourceLoc Tokenizer::make_loc(int line, int col) const {
  SourceLoc l;
  l.file = file_;
  l.line = line;
  l.col = col;
  return l;
}

void Tokenizer::advance() {
  if (text_[pos_] == '\n') { ++line_; col_ = 1; } else { ++col_; }
  ++pos_;
}

const Token& Tokenizer::peek() {
  if (!have_peek_) {
    peeked_ = scan();
    have_peek_ = true;
  }
  return peeked_;
}

Token Tokenizer::next() {
  if (have_peek_) {
    have_peek_ = false;
    return std::move(peeked_);
  }
  return scan();
}

Token Tokenizer::scan() {
  for (;;) {
    while (pos_ < text_.size() && is_space(static_cast<unsigned char>(text_[pos_]))) advance();
    if (pos_ < text_.size() && text_[pos_] == '#') {
      while (pos_ < text_.size() && text_[pos_] != '\n') advance();
      continue;
    }
    break;
  }
  Token t;
  t.loc = make_loc(line_, col_);
  if (pos_ >= text_.size()) {
    t.kind = Token::Kind::End;
    return t;
  }
  const char c = text_[pos_];
  if (c == '[' || c == ']') {
    t.kind = c == '[' ? Token::Kind::LBracket : Token::Kind::RBracket;
    t.text = std::string(1, c);
    advance();
    return t;
  }
  if (c == '"') {
    t.kind = Token::Kind::String;
    advance();
    for (;;) {
      // A newline ends the line before the string is closed: pbrt-v3 treats
      // this as unterminated too, and it stops a stray quote swallowing a file.
      if (pos_ >= text_.size() || text_[pos_] == '\n')
        throw SceneError(t.loc, "unterminated string");
      char ch = text_[pos_];
      if (ch == '"') { advance(); break; }
      if (ch == '\\') {
        advance();
        if (pos_ >= text_.size() || text_[pos_] == '\n') throw SceneError(t.loc, "unterminated string");
        char e = text_[pos_];
        switch (e) {
          case 'n': t.text += '\n'; break;
          case 't': t.text += '\t'; break;
          case 'r': t.text += '\r'; break;
          case 'b': t.text += '\b'; break;
          case 'f': t.text += '\f'; break;
          default: t.text += e; break;  // \\ \" \' and anything else: the byte itself
        }
        advance();
        continue;
      }
      t.text += ch;
      advance();
    }
    return t;
  }
  t.kind = Token::Kind::Word;
  const size_t start = pos_;
  while (pos_ < text_.size() && !is_word_end(static_cast<unsigned char>(text_[pos_]))) advance();
  t.text = text_.substr(start, pos_ - start);
  return t;
}

std::string qstr(const std::string& s) {
  std::string out = "\"";
  size_t n = 0;
  for (unsigned char c : s) {
    if (++n > 64) { out += "..."; break; }
    if (c == '"' || c == '\\') { out += '\\'; out += static_cast<char>(c); }
    else if (c < 0x20 || c >= 0x7f) {
      char buf[8];
      std::snprintf(buf, sizeof buf, "\\x%02x", c);
      out += buf;
    } else {
      out += static_cast<char>(c);
    }
  }
  out += '"';
  return out;
}

}  // namespace tof::scene_detail
