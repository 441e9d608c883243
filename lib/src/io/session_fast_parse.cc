#include "session_fast_parse.h"

#include <charconv>
#include <cstdint>
#include <string>

namespace iloc::internal {
namespace {

// A cursor over one line. Every method returns false when the text is not
// what the fast path expects; the caller then gives up on the line.
class Cursor {
 public:
  explicit Cursor(std::string_view s) : p_(s.data()), end_(s.data() + s.size()) {}

  void SkipSpace() {
    while (p_ < end_ && (*p_ == ' ' || *p_ == '\t' || *p_ == '\r')) ++p_;
  }
  bool Eat(char c) {
    SkipSpace();
    if (p_ < end_ && *p_ == c) {
      ++p_;
      return true;
    }
    return false;
  }
  bool Peek(char c) {
    SkipSpace();
    return p_ < end_ && *p_ == c;
  }
  bool AtEnd() {
    SkipSpace();
    return p_ == end_;
  }
  // A string without escapes (an escape makes the line take the slow path).
  bool String(std::string_view* out) {
    if (!Eat('"')) return false;
    const char* start = p_;
    while (p_ < end_ && *p_ != '"') {
      const unsigned char c = static_cast<unsigned char>(*p_);
      if (c == '\\' || c < 0x20 || c >= 0x80) return false;  // slow path
      ++p_;
    }
    if (p_ == end_) return false;
    *out = std::string_view(start, static_cast<std::size_t>(p_ - start));
    ++p_;
    return true;
  }
  bool Key(std::string_view* key) { return String(key) && Eat(':'); }
  // A JSON number as a double: '-'? digit, no leading zeros, finite.
  bool Number(double* out) {
    SkipSpace();
    if (!JsonNumberStart()) return false;
    const auto r = std::from_chars(p_, end_, *out);
    if (r.ec != std::errc()) return false;  // e.g. 1e999: out of range
    if (!JsonNumberBody(p_, r.ptr)) return false;
    p_ = r.ptr;
    return true;
  }
  // A JSON integer (no fraction or exponent) that fits in int64.
  bool Integer(std::int64_t* out) {
    SkipSpace();
    if (!JsonNumberStart()) return false;
    const auto r = std::from_chars(p_, end_, *out);
    if (r.ec != std::errc()) return false;
    if (r.ptr < end_ && (*r.ptr == '.' || *r.ptr == 'e' || *r.ptr == 'E')) {
      return false;
    }
    p_ = r.ptr;
    return true;
  }
  template <int N>
  bool Vector(double* out) {
    if (!Eat('[')) return false;
    for (int i = 0; i < N; ++i) {
      if (i > 0 && !Eat(',')) return false;
      if (!Number(&out[i])) return false;
    }
    return Eat(']');
  }

 private:
  // [b, e) is a JSON number: int frac? exp? (from_chars also takes "1.").
  static bool JsonNumberBody(const char* b, const char* e) {
    auto digit = [](char ch) { return ch >= '0' && ch <= '9'; };
    if (b < e && *b == '-') ++b;
    while (b < e && digit(*b)) ++b;
    if (b < e && *b == '.') {
      ++b;
      if (b == e || !digit(*b)) return false;
      while (b < e && digit(*b)) ++b;
    }
    if (b < e && (*b == 'e' || *b == 'E')) {
      ++b;
      if (b < e && (*b == '+' || *b == '-')) ++b;
      if (b == e || !digit(*b)) return false;
      while (b < e && digit(*b)) ++b;
    }
    return b == e;
  }
  bool JsonNumberStart() const {
    const char* q = p_;
    if (q < end_ && *q == '-') ++q;
    if (q == end_ || *q < '0' || *q > '9') return false;
    if (*q == '0' && q + 1 < end_ && q[1] >= '0' && q[1] <= '9') return false;
    return true;
  }
  const char* p_;
  const char* end_;
};

// Skips the {"k":"<kind>" prefix that FastRecordKind recognised.
bool SkipKind(Cursor* c) {
  std::string_view key, kind;
  return c->Eat('{') && c->Key(&key) && key == "k" && c->String(&kind);
}

}  // namespace

std::string_view FastRecordKind(std::string_view line) {
  constexpr std::string_view kPrefix = "{\"k\":\"";
  if (line.substr(0, kPrefix.size()) != kPrefix) return {};
  const std::size_t end = line.find('"', kPrefix.size());
  if (end == std::string_view::npos) return {};
  return line.substr(kPrefix.size(), end - kPrefix.size());
}

bool FastParseImu(std::string_view line, ImuSample* s) {
  Cursor c(line);
  if (!SkipKind(&c)) return false;
  bool have_t = false;
  while (c.Eat(',')) {
    std::string_view key;
    if (!c.Key(&key)) return false;
    ImuField flag;
    Eigen::Vector3d* v = nullptr;
    if (key == "t_ns") {
      if (have_t || !c.Integer(&s->t_ns)) return false;
      have_t = true;
      continue;
    } else if (key == "acc") {
      flag = kImuAccel, v = &s->accel_mps2;
    } else if (key == "gyr") {
      flag = kImuGyro, v = &s->gyro_radps;
    } else if (key == "mag") {
      flag = kImuMag, v = &s->mag_ut;
    } else if (key == "lin") {
      flag = kImuLinearAccel, v = &s->linear_accel_mps2;
    } else if (key == "acc_raw") {
      flag = kImuAccelRaw, v = &s->accel_raw_mps2;
    } else if (key == "gyr_raw") {
      flag = kImuGyroRaw, v = &s->gyro_raw_radps;
    } else if (key == "mag_raw") {
      flag = kImuMagRaw, v = &s->mag_raw_ut;
    } else if (key == "rot") {
      if (s->Has(kImuRotation)) return false;
      double q[4];
      if (!c.Vector<4>(q)) return false;
      s->rotation = Eigen::Quaterniond(q[0], q[1], q[2], q[3]);
      s->fields |= kImuRotation;
      continue;
    } else {
      return false;
    }
    if (s->Has(flag) || !c.Vector<3>(v->data())) return false;
    s->fields |= flag;
  }
  return have_t && c.Eat('}') && c.AtEnd();
}

bool FastParseScan(std::string_view line, WifiScan* scan) {
  Cursor c(line);
  if (!SkipKind(&c)) return false;
  std::string_view key;
  if (!c.Eat(',') || !c.Key(&key) || key != "t_ns" || !c.Integer(&scan->t_ns)) {
    return false;
  }
  if (!c.Eat(',') || !c.Key(&key) || key != "readings" || !c.Eat('[')) {
    return false;
  }
  bool first = true;
  while (!c.Peek(']')) {
    if (!first && !c.Eat(',')) return false;
    first = false;
    if (!c.Eat('{')) return false;
    WifiReading r;
    r.last_seen_t_ns = scan->t_ns;
    unsigned seen = 0;  // bit per key, so a duplicate key takes the slow path
    bool first_key = true;
    while (!c.Peek('}')) {
      if (!first_key && !c.Eat(',')) return false;
      first_key = false;
      if (!c.Key(&key)) return false;
      unsigned bit;
      std::string_view text;
      if (key == "bssid") {
        bit = 1;
        if (!c.String(&text)) return false;
        r.bssid.assign(text);
      } else if (key == "ssid") {
        bit = 2;
        if (!c.String(&text)) return false;
        r.ssid.assign(text);
      } else if (key == "rssi_dbm") {
        bit = 4;
        if (!c.Number(&r.rssi_dbm)) return false;
      } else if (key == "freq_mhz") {
        bit = 8;
        std::int64_t f;
        if (!c.Integer(&f) || f < INT32_MIN || f > INT32_MAX) return false;
        r.freq_mhz = static_cast<int>(f);
      } else if (key == "last_seen_t_ns") {
        bit = 16;
        if (!c.Integer(&r.last_seen_t_ns)) return false;
      } else {
        return false;
      }
      if (seen & bit) return false;
      seen |= bit;
    }
    c.Eat('}');
    if ((seen & 5u) != 5u) return false;  // bssid and rssi_dbm are required
    scan->readings.push_back(std::move(r));
  }
  return c.Eat(']') && c.Eat('}') && c.AtEnd();
}

bool FastParseMark(std::string_view line, MarkedLocation* mark) {
  Cursor c(line);
  if (!SkipKind(&c)) return false;
  std::string_view key;
  return c.Eat(',') && c.Key(&key) && key == "t_ns" && c.Integer(&mark->t_ns) && c.Eat(',') &&
         c.Key(&key) && key == "x_m" && c.Number(&mark->x_m) && c.Eat(',') && c.Key(&key) &&
         key == "y_m" && c.Number(&mark->y_m) && c.Eat('}') && c.AtEnd();
}

}  // namespace iloc::internal
