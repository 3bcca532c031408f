<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="seed" value="0"/>
    <integrator type="path">
        <integer name="max_depth" value="3"/>
        <boolean name="hide_emitters" value="false"/>
    </integrator>
    <sensor type="perspective">
        <transform name="to_world">
            <matrix value="-1.0 0.0 0.0 0.699999988079071 0.0 1.0 0.0 0.0 0.0 0.0 -1.0 1.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <float name="fov" value="33.39848846798724"/>
        <string name="fov_axis" value="x"/>
        <float name="principal_point_offset_x" value="0.0"/>
        <float name="principal_point_offset_y" value="0.0"/>
        <float name="near_clip" value="0.001"/>
        <float name="far_clip" value="12.0"/>
        <film type="hdrfilm" name="film">
            <integer name="width" value="256"/>
            <integer name="height" value="256"/>
            <rfilter type="box" name="rfilter"/>
            <string name="pixel_format" value="luminance"/>
            <string name="component_format" value="float32"/>
        </film>
        <sampler type="independent" name="sampler">
            <integer name="sample_count" value="$spp"/>
            <integer name="seed" value="$seed"/>
        </sampler>
    </sensor>
    <shape type="ply" id="wall">
        <string name="filename" value="meshes/wall.ply"/>
        <boolean name="face_normals" value="true"/>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00000">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.17499999701976776 0.02500000037252903 0.0 0.0 0.17499999701976776 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00001">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.125 0.02500000037252903 0.0 0.0 0.17499999701976776 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00002">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.07500000298023224 0.02500000037252903 0.0 0.0 0.17499999701976776 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00003">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.02500000037252903 0.02500000037252903 0.0 0.0 0.17499999701976776 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00004">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.02500000037252903 0.02500000037252903 0.0 0.0 0.17499999701976776 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00005">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.07500000298023224 0.02500000037252903 0.0 0.0 0.17499999701976776 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00006">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.125 0.02500000037252903 0.0 0.0 0.17499999701976776 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00007">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.17499999701976776 0.02500000037252903 0.0 0.0 0.17499999701976776 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00008">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.17499999701976776 0.02500000037252903 0.0 0.0 0.125 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00009">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.125 0.02500000037252903 0.0 0.0 0.125 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00010">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.07500000298023224 0.02500000037252903 0.0 0.0 0.125 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00011">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.02500000037252903 0.02500000037252903 0.0 0.0 0.125 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00012">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.02500000037252903 0.02500000037252903 0.0 0.0 0.125 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00013">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.07500000298023224 0.02500000037252903 0.0 0.0 0.125 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00014">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.125 0.02500000037252903 0.0 0.0 0.125 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00015">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.17499999701976776 0.02500000037252903 0.0 0.0 0.125 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00016">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.17499999701976776 0.02500000037252903 0.0 0.0 0.07500000298023224 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00017">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.125 0.02500000037252903 0.0 0.0 0.07500000298023224 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00018">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.07500000298023224 0.02500000037252903 0.0 0.0 0.07500000298023224 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00019">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.02500000037252903 0.02500000037252903 0.0 0.0 0.07500000298023224 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00020">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.02500000037252903 0.02500000037252903 0.0 0.0 0.07500000298023224 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00021">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.07500000298023224 0.02500000037252903 0.0 0.0 0.07500000298023224 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00022">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.125 0.02500000037252903 0.0 0.0 0.07500000298023224 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00023">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.17499999701976776 0.02500000037252903 0.0 0.0 0.07500000298023224 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00024">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.17499999701976776 0.02500000037252903 0.0 0.0 0.02500000037252903 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00025">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.125 0.02500000037252903 0.0 0.0 0.02500000037252903 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00026">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.07500000298023224 0.02500000037252903 0.0 0.0 0.02500000037252903 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00027">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.02500000037252903 0.02500000037252903 0.0 0.0 0.02500000037252903 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00028">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.02500000037252903 0.02500000037252903 0.0 0.0 0.02500000037252903 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00029">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.07500000298023224 0.02500000037252903 0.0 0.0 0.02500000037252903 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00030">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.125 0.02500000037252903 0.0 0.0 0.02500000037252903 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00031">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.17499999701976776 0.02500000037252903 0.0 0.0 0.02500000037252903 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00032">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.17499999701976776 0.02500000037252903 0.0 0.0 -0.02500000037252903 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00033">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.125 0.02500000037252903 0.0 0.0 -0.02500000037252903 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00034">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.07500000298023224 0.02500000037252903 0.0 0.0 -0.02500000037252903 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00035">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.02500000037252903 0.02500000037252903 0.0 0.0 -0.02500000037252903 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00036">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.02500000037252903 0.02500000037252903 0.0 0.0 -0.02500000037252903 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00037">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.07500000298023224 0.02500000037252903 0.0 0.0 -0.02500000037252903 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00038">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.125 0.02500000037252903 0.0 0.0 -0.02500000037252903 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00039">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.17499999701976776 0.02500000037252903 0.0 0.0 -0.02500000037252903 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00040">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.17499999701976776 0.02500000037252903 0.0 0.0 -0.07500000298023224 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00041">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.125 0.02500000037252903 0.0 0.0 -0.07500000298023224 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00042">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.07500000298023224 0.02500000037252903 0.0 0.0 -0.07500000298023224 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00043">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.02500000037252903 0.02500000037252903 0.0 0.0 -0.07500000298023224 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00044">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.02500000037252903 0.02500000037252903 0.0 0.0 -0.07500000298023224 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00045">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.07500000298023224 0.02500000037252903 0.0 0.0 -0.07500000298023224 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00046">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.125 0.02500000037252903 0.0 0.0 -0.07500000298023224 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00047">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.17499999701976776 0.02500000037252903 0.0 0.0 -0.07500000298023224 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00048">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.17499999701976776 0.02500000037252903 0.0 0.0 -0.125 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00049">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.125 0.02500000037252903 0.0 0.0 -0.125 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00050">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.07500000298023224 0.02500000037252903 0.0 0.0 -0.125 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00051">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.02500000037252903 0.02500000037252903 0.0 0.0 -0.125 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00052">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.02500000037252903 0.02500000037252903 0.0 0.0 -0.125 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00053">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.07500000298023224 0.02500000037252903 0.0 0.0 -0.125 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00054">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.125 0.02500000037252903 0.0 0.0 -0.125 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00055">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.17499999701976776 0.02500000037252903 0.0 0.0 -0.125 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00056">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.17499999701976776 0.02500000037252903 0.0 0.0 -0.17499999701976776 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00057">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.125 0.02500000037252903 0.0 0.0 -0.17499999701976776 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00058">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.07500000298023224 0.02500000037252903 0.0 0.0 -0.17499999701976776 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00059">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 -0.02500000037252903 0.02500000037252903 0.0 0.0 -0.17499999701976776 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00060">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.02500000037252903 0.02500000037252903 0.0 0.0 -0.17499999701976776 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00061">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.07500000298023224 0.02500000037252903 0.0 0.0 -0.17499999701976776 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00062">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.125 0.02500000037252903 0.0 0.0 -0.17499999701976776 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.0"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="target_cell_00063">
        <transform name="to_world">
            <matrix value="0.0 0.02500000037252903 0.0 0.17499999701976776 0.02500000037252903 0.0 0.0 -0.17499999701976776 0.0 0.0 -1.0 0.5 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="occluder">
        <transform name="to_world">
            <matrix value="0.3499999940395355 0.0 0.0 0.05000000074505806 0.0 0.25 0.0 0.0 0.0 0.0 1.0 0.6000000238418579 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="twosided" name="bsdf">
            <bsdf type="diffuse" name="bsdf">
                <texture type="uniform" name="reflectance">
                    <float name="value" value="0.5"/>
                </texture>
            </bsdf>
        </bsdf>
    </shape>
</scene>
