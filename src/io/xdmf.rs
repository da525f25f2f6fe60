//! XDMF sidecars: a small XML file next to an HDF5 file that tells ParaView (or VisIt)
//! how to show the particles as points with their radius and velocity.

use crate::error::{Error, Result};
use std::path::Path;

/// Write `<h5 stem>.xmf` beside `h5` for `n` particles stored under `/<group>/`.
pub fn write_sidecar(h5: &Path, n: usize, group: &str) -> Result<()> {
    let xmf = h5.with_extension("xmf");
    let tmp = super::temp_path(&xmf);
    write_sidecar_at(&tmp, h5, n, group)?;
    super::rename_into_place(&tmp, &xmf)
}

/// The sidecar of `h5` written at `xmf` (a temporary name the caller renames).
pub fn write_sidecar_at(xmf: &Path, h5: &Path, n: usize, group: &str) -> Result<()> {
    let file = h5
        .file_name()
        .map(|f| f.to_string_lossy().to_string())
        .unwrap_or_default();
    let text = format!(
        r#"<?xml version="1.0" ?>
<!DOCTYPE Xdmf SYSTEM "Xdmf.dtd" []>
<Xdmf Version="3.0">
  <Domain>
    <Grid Name="particles" GridType="Uniform">
      <Topology TopologyType="Polyvertex" NumberOfElements="{n}"/>
      <Geometry GeometryType="XYZ">
        <DataItem Dimensions="{n} 3" NumberType="Float" Precision="8" Format="HDF">{file}:/{group}/position</DataItem>
      </Geometry>
      <Attribute Name="radius" AttributeType="Scalar" Center="Node">
        <DataItem Dimensions="{n}" NumberType="Float" Precision="8" Format="HDF">{file}:/{group}/radius</DataItem>
      </Attribute>
      <Attribute Name="velocity" AttributeType="Vector" Center="Node">
        <DataItem Dimensions="{n} 3" NumberType="Float" Precision="8" Format="HDF">{file}:/{group}/velocity</DataItem>
      </Attribute>
      <Attribute Name="angular_velocity" AttributeType="Vector" Center="Node">
        <DataItem Dimensions="{n} 3" NumberType="Float" Precision="8" Format="HDF">{file}:/{group}/angular_velocity</DataItem>
      </Attribute>
      <Attribute Name="id" AttributeType="Scalar" Center="Node">
        <DataItem Dimensions="{n}" NumberType="UInt" Precision="8" Format="HDF">{file}:/{group}/id</DataItem>
      </Attribute>
    </Grid>
  </Domain>
</Xdmf>
"#
    );
    std::fs::write(xmf, text)
        .map_err(|e| Error::run(format!("{}: cannot write: {e}", xmf.display())))
}
