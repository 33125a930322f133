# Writes the AppStream metainfo from its template (cmake -P):
#   -DINPUT=template -DOUTPUT=file -DVERSION=x.y.z -DRELEASE_DATE=YYYY-MM-DD
#   [-DHOMEPAGE_URL=https://...] [-DSCREENSHOT_BASE_URL=https://... -DIMAGE_DIR=docs/images]
# The screenshots are the user guide's pictures (docs/images, made by `skinstudio gui
# --screenshot` through scripts/screenshots.sh) as published under SCREENSHOT_BASE_URL; AppStream
# accepts only web addresses for them, so without a base URL the metainfo has none.
foreach(var INPUT OUTPUT VERSION RELEASE_DATE)
  if(NOT DEFINED ${var} OR "${${var}}" STREQUAL "")
    message(FATAL_ERROR "make_metainfo.cmake: -D${var}= is required")
  endif()
endforeach()
if(NOT RELEASE_DATE MATCHES "^[0-9][0-9][0-9][0-9]-[0-9][0-9]-[0-9][0-9]$")
  message(FATAL_ERROR "make_metainfo.cmake: RELEASE_DATE '${RELEASE_DATE}' is not YYYY-MM-DD")
endif()
foreach(var HOMEPAGE_URL SCREENSHOT_BASE_URL)
  if(DEFINED ${var} AND NOT "${${var}}" STREQUAL "" AND NOT "${${var}}" MATCHES "^https?://")
    message(FATAL_ERROR "make_metainfo.cmake: ${var} '${${var}}' is not an http(s) address")
  endif()
endforeach()

set(SKIN_VERSION "${VERSION}")
set(SKIN_RELEASE_DATE "${RELEASE_DATE}")
set(SKIN_METAINFO_URLS "")
if(HOMEPAGE_URL)
  set(SKIN_METAINFO_URLS "  <url type=\"homepage\">${HOMEPAGE_URL}</url>\n")
endif()
set(SKIN_METAINFO_SCREENSHOTS "")
if(SCREENSHOT_BASE_URL)
  if(NOT IMAGE_DIR)
    message(FATAL_ERROR "make_metainfo.cmake: SCREENSHOT_BASE_URL needs -DIMAGE_DIR=")
  endif()
  string(REGEX REPLACE "/+$" "" base "${SCREENSHOT_BASE_URL}")
  # name|caption, in the order a software centre shows them; the first is the default.
  set(shots
      "fit.png|Parameter maps fitted from a capture of the LED sphere"
      "render.png|Relighting the maps with subsurface scattering"
      "capture.png|A capture session with nine cameras and the LED sphere"
      "antera.png|An Antera 3D export remapped to the skin model")
  string(APPEND SKIN_METAINFO_SCREENSHOTS "  <screenshots>\n")
  set(type " type=\"default\"")
  foreach(shot IN LISTS shots)
    string(REPLACE "|" ";" parts "${shot}")
    list(GET parts 0 file)
    list(GET parts 1 caption)
    # The PNG's size from its IHDR chunk (bytes 16-23: width, height, big-endian).
    if(NOT EXISTS "${IMAGE_DIR}/${file}")
      message(FATAL_ERROR "make_metainfo.cmake: screenshot ${IMAGE_DIR}/${file} is missing")
    endif()
    file(READ "${IMAGE_DIR}/${file}" ihdr OFFSET 16 LIMIT 8 HEX)
    string(SUBSTRING "${ihdr}" 0 8 width_hex)
    string(SUBSTRING "${ihdr}" 8 8 height_hex)
    math(EXPR width "0x${width_hex}")
    math(EXPR height "0x${height_hex}")
    string(APPEND SKIN_METAINFO_SCREENSHOTS
           "    <screenshot${type}>\n"
           "      <caption>${caption}</caption>\n"
           "      <image type=\"source\" width=\"${width}\" height=\"${height}\">${base}/${file}</image>\n"
           "    </screenshot>\n")
    set(type "")
  endforeach()
  string(APPEND SKIN_METAINFO_SCREENSHOTS "  </screenshots>\n")
endif()
configure_file("${INPUT}" "${OUTPUT}.part" @ONLY)
file(RENAME "${OUTPUT}.part" "${OUTPUT}")
