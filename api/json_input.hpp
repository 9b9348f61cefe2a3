// Untrusted JSON text in: parsed once, here, with its nesting depth bounded and every error
// naming where it happened. A 70,000-deep array inside an ignored member must be refused
// before it is built, and a number that overflows a double (1e400) is a bad value of the field
// it was given for, not an internal error.
#pragma once

#include <string>

#include <nlohmann/json.hpp>

namespace colony::api {

// Deepest nesting a run spec (or an execute request around one) may have. A spec is 3 levels
// deep ({"params": {"E": ...}}); an OGC execute request adds one.
inline constexpr int kMaxJsonDepth = 16;
// SpecError::rule of text that is not JSON at all (the other errors name a field).
inline constexpr const char* kMalformedJson = "malformed-json";

// Parses `text`; throws SpecError with the JSON path of the offending value ("params.phi",
// "derived.x[3]") and the reason: malformed text (with its byte offset), a number out of a
// double's range, or nesting deeper than `max_depth`.
nlohmann::json parse_json(const std::string& text, int max_depth = kMaxJsonDepth);

}  // namespace colony::api
