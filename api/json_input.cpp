#include "api/json_input.hpp"

#include <optional>
#include <vector>

#include "api/run_spec.hpp"

namespace colony::api {

using nlohmann::json;

namespace {

// nlohmann's own DOM builder, with a path and a depth kept beside it. Returning false from a
// callback stops the parse at once: nothing deeper than the bound is ever allocated.
class BoundedSax {
 public:
  BoundedSax(json& root, int max_depth) : dom_(root, false), max_depth_(max_depth) {}

  bool null() { dom_.null(); return value_done(); }
  bool boolean(bool v) { dom_.boolean(v); return value_done(); }
  bool number_integer(json::number_integer_t v) { dom_.number_integer(v); return value_done(); }
  bool number_unsigned(json::number_unsigned_t v) { dom_.number_unsigned(v); return value_done(); }
  bool number_float(json::number_float_t v, const std::string& s) { dom_.number_float(v, s); return value_done(); }
  bool string(std::string& v) { dom_.string(v); return value_done(); }
  bool binary(json::binary_t& v) { dom_.binary(v); return value_done(); }
  bool start_object(std::size_t n) { return open(false) && dom_.start_object(n); }
  bool key(std::string& k) {
    frames_.back().key = k;
    return dom_.key(k);
  }
  bool end_object() { frames_.pop_back(); dom_.end_object(); return value_done(); }
  bool start_array(std::size_t n) { return open(true) && dom_.start_array(n); }
  bool end_array() { frames_.pop_back(); dom_.end_array(); return value_done(); }
  bool parse_error(std::size_t position, const std::string& token, const nlohmann::detail::exception& ex) {
    if (ex.id == 406)  // out_of_range.406: the number does not fit a double
      error_ = SpecError(path(), "the number " + token + " is out of range (a double holds magnitudes up to 1.8e308)");
    else
      error_ = SpecError("", "malformed JSON at byte " + std::to_string(position) + ": " + ex.what(), kMalformedJson);
    return false;
  }

  const std::optional<SpecError>& error() const { return error_; }

 private:
  struct Frame {
    bool array = false;
    std::string key;
    std::size_t index = 0;
  };
  bool open(bool array) {
    if (static_cast<int>(frames_.size()) >= max_depth_) {
      error_ = SpecError(path(), "nested deeper than " + std::to_string(max_depth_) + " levels");
      return false;
    }
    frames_.push_back({array, "", 0});
    return true;
  }
  bool value_done() {
    if (!frames_.empty() && frames_.back().array) ++frames_.back().index;
    return true;
  }
  // The path of the value being parsed now: params.E, derived.x[3].
  std::string path() const {
    std::string p;
    for (const Frame& f : frames_) {
      if (f.array) {
        p += '[';
        p += std::to_string(f.index);
        p += ']';
      } else if (!f.key.empty()) {
        if (!p.empty()) p += '.';
        p += f.key;
      }
    }
    return p;
  }

  nlohmann::detail::json_sax_dom_parser<json> dom_;
  int max_depth_;
  std::vector<Frame> frames_;
  std::optional<SpecError> error_;
};

}  // namespace

json parse_json(const std::string& text, int max_depth) {
  json root;
  BoundedSax sax(root, max_depth);
  const bool ok = json::sax_parse(text, &sax, json::input_format_t::json, /*strict=*/true);
  if (sax.error()) throw *sax.error();
  if (!ok) throw SpecError("", "malformed JSON", kMalformedJson);
  return root;
}

}  // namespace colony::api
