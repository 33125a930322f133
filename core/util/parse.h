#pragma once
// Parsing of short numeric lists given on command lines and in files ("380:780:5", "X,Y,Z",
// "256,10,256,4"): one error style naming the whole text and the bad field.
#include <string_view>
#include <vector>

namespace skin {

// Exactly `count` finite numbers separated by `separator`; `what` names the value in errors.
std::vector<double> parseNumberList(std::string_view text, char separator, std::size_t count,
                                    std::string_view what);

// One finite number; `what` names the value in errors.
double parseNumber(std::string_view text, std::string_view what);

}  // namespace skin
