<scene version="3.0.0">
    <bsdf type="twosided" id="surface">
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf>
    </bsdf>
    <sensor type="perspective" id="view_00">
        <float name="fov" value="65"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><matrix value="-0.999541179 -0.0121798327 -0.0277323434 0.1 0 0.915587422 -0.402118979 2 0.0302891266 -0.401934478 -0.915167331 2.4 0 0 0 1"/></transform>
        <film type="hdrfilm"><integer name="width" value="512"/><integer name="height" value="512"/></film>
    </sensor>
    <sensor type="perspective" id="view_01">
        <float name="fov" value="65"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><matrix value="-0.893091216 -0.180903528 -0.411900465 1.48527104 0 0.915587422 -0.402118979 2 0.449875627 -0.359128928 -0.817703084 2.04855387 0 0 0 1"/></transform>
        <film type="hdrfilm"><integer name="width" value="512"/><integer name="height" value="512"/></film>
    </sensor>
    <sensor type="perspective" id="view_02">
        <float name="fov" value="65"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><matrix value="-0.918692692 0.158826173 0.361632388 -1.30400949 0 0.915587422 -0.402118979 2 -0.394973084 -0.369423767 -0.841143473 2.13307752 0 0 0 1"/></transform>
        <film type="hdrfilm"><integer name="width" value="512"/><integer name="height" value="512"/></film>
    </sensor>
    <sensor type="perspective" id="view_03">
        <float name="fov" value="65"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><matrix value="-0.999541179 -0.0227588719 -0.019986619 0.0720697085 0 0.659861186 -0.751387526 3.25942674 0.0302891266 -0.751042774 -0.659558428 1.47830038 0 0 0 1"/></transform>
        <film type="hdrfilm"><integer name="width" value="512"/><integer name="height" value="512"/></film>
    </sensor>
    <sensor type="perspective" id="view_04">
        <float name="fov" value="65"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><matrix value="-0.999541179 0.00068151755 -0.0302814585 0.109191849 0 0.999746834 0.0225004028 0.468865844 0.0302891266 0.0224900792 -0.999288129 2.70333101 0 0 0 1"/></transform>
        <film type="hdrfilm"><integer name="width" value="512"/><integer name="height" value="512"/></film>
    </sensor>
    <shape type="ply" id="floor">
        <string name="filename" value="meshes/floor.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="walls">
        <string name="filename" value="meshes/walls.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="bathtub">
        <string name="filename" value="meshes/bathtub.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="tub_faucet">
        <string name="filename" value="meshes/tub_faucet.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="sink_cabinet">
        <string name="filename" value="meshes/sink_cabinet.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="basin">
        <string name="filename" value="meshes/basin.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="sink_faucet">
        <string name="filename" value="meshes/sink_faucet.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="mirror">
        <string name="filename" value="meshes/mirror.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="toilet">
        <string name="filename" value="meshes/toilet.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="towel_rail">
        <string name="filename" value="meshes/towel_rail.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="towel">
        <string name="filename" value="meshes/towel.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="bath_mat">
        <string name="filename" value="meshes/bath_mat.ply"/>
        <ref id="surface"/>
    </shape>
</scene>
