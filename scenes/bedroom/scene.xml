<scene version="3.0.0">
    <bsdf type="twosided" id="surface">
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf>
    </bsdf>
    <sensor type="perspective" id="view_00">
        <float name="fov" value="65"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><matrix value="-0.998052578 -0.0264331647 -0.0565007822 0.2 0 0.905776444 -0.423755866 2 0.0623782862 -0.422930635 -0.904012515 2.4 0 0 0 1"/></transform>
        <film type="hdrfilm"><integer name="width" value="512"/><integer name="height" value="512"/></film>
    </sensor>
    <sensor type="perspective" id="view_01">
        <float name="fov" value="65"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><matrix value="-0.878180621 -0.202694793 -0.433259297 1.53363999 0 0.905776444 -0.423755866 2 0.478329172 -0.37213419 -0.79543532 2.01566127 0 0 0 1"/></transform>
        <film type="hdrfilm"><integer name="width" value="512"/><integer name="height" value="512"/></film>
    </sensor>
    <sensor type="perspective" id="view_02">
        <float name="fov" value="65"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><matrix value="-0.930905027 0.154781627 0.330845099 -1.17111688 0 0.905776444 -0.423755866 2 -0.365261319 -0.394476466 -0.843191844 2.18470857 0 0 0 1"/></transform>
        <film type="hdrfilm"><integer name="width" value="512"/><integer name="height" value="512"/></film>
    </sensor>
    <sensor type="perspective" id="view_03">
        <float name="fov" value="65"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><matrix value="-0.998052578 -0.0478348454 -0.0400359608 0.141718253 0 0.641825276 -0.766850908 3.21447891 0.0623782862 -0.765357526 -0.640575372 1.46749205 0 0 0 1"/></transform>
        <film type="hdrfilm"><integer name="width" value="512"/><integer name="height" value="512"/></film>
    </sensor>
    <sensor type="perspective" id="view_04">
        <float name="fov" value="65"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><matrix value="-0.998052578 -7.83206437e-05 -0.062378237 0.220804862 0 0.999999212 -0.00125557543 0.504444453 0.0623782862 -0.0012531303 -0.998051792 2.73287779 0 0 0 1"/></transform>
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
    <shape type="ply" id="bed_frame">
        <string name="filename" value="meshes/bed_frame.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="bed_headboard">
        <string name="filename" value="meshes/bed_headboard.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="mattress">
        <string name="filename" value="meshes/mattress.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="blanket">
        <string name="filename" value="meshes/blanket.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="pillows">
        <string name="filename" value="meshes/pillows.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="nightstand_left">
        <string name="filename" value="meshes/nightstand_left.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="nightstand_right">
        <string name="filename" value="meshes/nightstand_right.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="lamp_base">
        <string name="filename" value="meshes/lamp_base.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="lamp_pole">
        <string name="filename" value="meshes/lamp_pole.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="lamp_shade">
        <string name="filename" value="meshes/lamp_shade.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="vase">
        <string name="filename" value="meshes/vase.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="wardrobe">
        <string name="filename" value="meshes/wardrobe.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="wardrobe_handles">
        <string name="filename" value="meshes/wardrobe_handles.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="rug">
        <string name="filename" value="meshes/rug.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="picture_frame">
        <string name="filename" value="meshes/picture_frame.ply"/>
        <ref id="surface"/>
    </shape>
</scene>
