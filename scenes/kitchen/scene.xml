<scene version="3.0.0">
    <bsdf type="twosided" id="surface">
        <bsdf type="diffuse"><rgb name="reflectance" value="0.6"/></bsdf>
    </bsdf>
    <sensor type="perspective" id="view_00">
        <float name="fov" value="65"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><matrix value="-0.995634226 -0.0383848513 -0.0850828484 0.3 0 0.911529916 -0.411233767 2.1 0.0933407087 -0.409438414 -0.907550383 2.5 0 0 0 1"/></transform>
        <film type="hdrfilm"><integer name="width" value="512"/><integer name="height" value="512"/></film>
    </sensor>
    <sensor type="perspective" id="view_01">
        <float name="fov" value="65"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><matrix value="-0.862903564 -0.20782464 -0.460658613 1.62427077 0 0.911529916 -0.411233767 2.1 0.505368617 -0.354855083 -0.786562414 2.07339944 0 0 0 1"/></transform>
        <film type="hdrfilm"><integer name="width" value="512"/><integer name="height" value="512"/></film>
    </sensor>
    <sensor type="perspective" id="view_02">
        <float name="fov" value="65"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><matrix value="-0.94179854 0.138247661 0.306436117 -1.0804861 0 0.911529916 -0.411233767 2.1 -0.336177795 -0.387299362 -0.858477545 2.3269704 0 0 0 1"/></transform>
        <film type="hdrfilm"><integer name="width" value="512"/><integer name="height" value="512"/></film>
    </sensor>
    <sensor type="perspective" id="view_03">
        <float name="fov" value="65"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><matrix value="-0.995634226 -0.0707460551 -0.0608891089 0.214693478 0 0.652331762 -0.757933554 3.3224548 0.0933407087 -0.754624588 -0.649483829 1.59006377 0 0 0 1"/></transform>
        <film type="hdrfilm"><integer name="width" value="512"/><integer name="height" value="512"/></film>
    </sensor>
    <sensor type="perspective" id="view_04">
        <float name="fov" value="65"/>
        <string name="fov_axis" value="x"/>
        <transform name="to_world"><matrix value="-0.995634226 0.00116907588 -0.0933333872 0.329091194 0 0.999921561 0.0125248233 0.605837786 0.0933407087 0.0124701427 -0.99555613 2.81030607 0 0 0 1"/></transform>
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
    <shape type="ply" id="lower_cabinets">
        <string name="filename" value="meshes/lower_cabinets.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="countertop">
        <string name="filename" value="meshes/countertop.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="upper_cabinets">
        <string name="filename" value="meshes/upper_cabinets.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="cabinet_handles">
        <string name="filename" value="meshes/cabinet_handles.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="fridge">
        <string name="filename" value="meshes/fridge.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="oven_door">
        <string name="filename" value="meshes/oven_door.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="faucet">
        <string name="filename" value="meshes/faucet.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="table">
        <string name="filename" value="meshes/table.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="table_legs">
        <string name="filename" value="meshes/table_legs.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="chairs">
        <string name="filename" value="meshes/chairs.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="chair_legs">
        <string name="filename" value="meshes/chair_legs.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="bowl">
        <string name="filename" value="meshes/bowl.ply"/>
        <ref id="surface"/>
    </shape>
    <shape type="ply" id="vase">
        <string name="filename" value="meshes/vase.ply"/>
        <ref id="surface"/>
    </shape>
</scene>
