#pragma once
/// Floor plans: where a walker can be. An ILC floor folder
/// (../shared/data/ilc/site2/F3) has geojson_map.json, the plan in WGS84
/// lon/lat (feature 0 the floor's outline, the others shops and other
/// places a corridor walker does not enter), and floor_info.json with the
/// floor's width and height in metres. No transform between the two is
/// given: the plan's bounding box spans [0, width] x [0, height] of the
/// waypoints' frame (checked: all 417 waypoints of site2 F3/F4 fall inside
/// the outline and none in a shop).
///
/// The plan's types and the WalkableGrid rasterised from it are in
/// core/walkable_grid.h.

#include <string>

#include "iloc/core/walkable_grid.h"

namespace iloc {

/// Reads DIR/geojson_map.json and DIR/floor_info.json.
/// @throws ParseError naming the file and the field.
FloorPlan ReadIlcFloorPlan(const std::string& dir);

}  // namespace iloc
