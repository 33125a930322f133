<?xml version="1.0" encoding="UTF-8"?>
<!-- skinstudio's file types, for shared-mime-info (installed as
     share/mime/packages/org.skinstudio.skinstudio.xml). Both are recognised by content: each
     also claims its parent's glob, so that the name alone is ambiguous and the desktop (GIO and
     Qt alike) sniffs the content, which only skinstudio's own files match; other EXR and JSON
     files keep their usual types. test_package checks this with both implementations. -->
<mime-info xmlns="http://www.freedesktop.org/standards/shared-mime-info">
  <mime-type type="application/x-skinstudio-maps">
    <comment>skinstudio parameter-map bundle</comment>
    <sub-class-of type="image/x-exr"/>
    <generic-icon name="image-x-generic"/>
    <!-- An OpenEXR file (magic 76 2f 31 01) whose header holds the skinstudio:metadata
         attribute with "format": "skinstudio-maps" (docs/formats.md). Header attributes are
         written in name order, so the metadata follows the channel list within a few KiB. -->
    <glob pattern="*.exr"/>
    <magic priority="60">
      <match type="little32" value="0x01312f76" offset="0">
        <match type="string" value="skinstudio-maps" offset="4:16384"/>
      </match>
    </magic>
  </mime-type>
  <mime-type type="application/x-skinstudio-session">
    <comment>skinstudio capture session</comment>
    <sub-class-of type="application/json"/>
    <generic-icon name="folder-pictures"/>
    <!-- session.json of a capture session: "format": "skinstudio-capture-session". -->
    <glob pattern="*.json"/>
    <magic priority="60">
      <match type="string" value="&quot;skinstudio-capture-session&quot;" offset="0:8192"/>
    </magic>
  </mime-type>
</mime-info>
