#pragma once
// What the floor report (report.cc) and the night's index (report_index.cc)
// share: table cells, reading a JSON object file leniently, the page's
// common style and the script's test of whether an <svg> drew something.

#include <string>
#include <vector>

#include <nlohmann/json.hpp>

namespace iloc::tools {

/// <td class="cls">text</td>, the text escaped.
std::string Td(const std::string& text, const std::string& cls = "");
/// <table class="rows"> and its head row.
std::string TableHead(const std::vector<std::string>& columns);

/// j[key] when j is an object and it is a number, else NaN.
double JsonNumber(const nlohmann::json& j, const char* key);

/// The JSON object in file `path` (summary.json), or null with *why set:
/// "cannot be opened", "not a JSON object", "not JSON: ...".
nlohmann::json ReadJsonObjectFile(const std::string& path, std::string* why);

/// CSS rules (no <style> tags) of both pages: body, h1, p.lead, p.note and
/// the tables of rows (table.rows).
extern const char* const kPageCss;

/// JavaScript (no <script> tags) defining ilocDrawn(svg): true when the
/// <svg> has a size on the page and data in a plot (an element inside a
/// plot's clipped group; the grid, frame and legend are outside it), so an
/// empty plot is not "drawn".
extern const char* const kDrawnJs;

}  // namespace iloc::tools
