<scene version="3.0.0">
    <bsdf type="twosided" id="surface">
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf>
    </bsdf>
    <sensor type="perspective" id="view_00">
        <float name="fov" value="65"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><matrix value="-1 0 0 0 0 0.905458936 -0.424433876 2 -0 -0.424433876 -0.905458936 2.5 0 0 0 1"/></transform>
        <film type="hdrfilm"><integer name="width" value="512"/><integer name="height" value="512"/></film>
    </sensor>
    <sensor type="perspective" id="view_01">
        <float name="fov" value="65"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><matrix value="-0.906307787 -0.179373507 -0.382663482 1.35237844 0 0.905458936 -0.424433876 2 0.422618262 -0.384667727 -0.820624485 2.20018492 0 0 0 1"/></transform>
        <film type="hdrfilm"><integer name="width" value="512"/><integer name="height" value="512"/></film>
    </sensor>
    <sensor type="perspective" id="view_02">
        <float name="fov" value="65"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><matrix value="-0.906307787 0.179373507 0.382663482 -1.35237844 0 0.905458936 -0.424433876 2 -0.422618262 -0.384667727 -0.820624485 2.20018492 0 0 0 1"/></transform>
        <film type="hdrfilm"><integer name="width" value="512"/><integer name="height" value="512"/></film>
    </sensor>
    <sensor type="perspective" id="view_03">
        <float name="fov" value="65"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><matrix value="-1 0 0 0 0 0.641250978 -0.767331209 3.21184012 -0 -0.767331209 -0.641250978 1.56625753 0 0 0 1"/></transform>
        <film type="hdrfilm"><integer name="width" value="512"/><integer name="height" value="512"/></film>
    </sensor>
    <sensor type="perspective" id="view_04">
        <float name="fov" value="65"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><matrix value="-1 0 0 0 0 0.999997991 -0.00200424552 0.507083243 -0 -0.00200424552 -0.999997991 2.83411231 0 0 0 1"/></transform>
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
    <shape type="ply" id="sofa">
        <string name="filename" value="meshes/sofa.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="cushions">
        <string name="filename" value="meshes/cushions.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="coffee_table">
        <string name="filename" value="meshes/coffee_table.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="coffee_table_legs">
        <string name="filename" value="meshes/coffee_table_legs.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="tv_stand">
        <string name="filename" value="meshes/tv_stand.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="tv">
        <string name="filename" value="meshes/tv.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="bookshelf">
        <string name="filename" value="meshes/bookshelf.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="books">
        <string name="filename" value="meshes/books.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="floor_lamp_base">
        <string name="filename" value="meshes/floor_lamp_base.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="floor_lamp_pole">
        <string name="filename" value="meshes/floor_lamp_pole.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="floor_lamp_shade">
        <string name="filename" value="meshes/floor_lamp_shade.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="rug">
        <string name="filename" value="meshes/rug.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="vase">
        <string name="filename" value="meshes/vase.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="picture_frame">
        <string name="filename" value="meshes/picture_frame.ply"/>
        <ref id="surface"/>
    </shape>
</scene>
