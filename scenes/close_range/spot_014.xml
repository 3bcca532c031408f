<scene version="3.0.0">
    <default name="spp" value="64"/>
    <default name="seed" value="0"/>
    <include filename="common.xml"/>
    <shape type="rectangle" id="spot_000">
        <transform name="to_world">
            <matrix value="0.0 0.0014979703119024634 0.0 -0.4000000059604645 -0.0014979703119024634 0.0 0.0 -0.20000000298023224 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_001">
        <transform name="to_world">
            <matrix value="0.0 0.0015072739915922284 0.0 -0.4000000059604645 -0.001489032176323235 0.0 0.0 -0.10000000149011612 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_002">
        <transform name="to_world">
            <matrix value="0.0 0.0014916994841769338 0.0 -0.4000000059604645 -0.0014627317432314157 0.0 0.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_003">
        <transform name="to_world">
            <matrix value="0.0 0.0015072739915922284 0.0 -0.4000000059604645 -0.001489032176323235 0.0 0.0 0.10000000149011612 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_004">
        <transform name="to_world">
            <matrix value="0.0 0.0014979703119024634 0.0 -0.4000000059604645 -0.0014979703119024634 0.0 0.0 0.20000000298023224 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_005">
        <transform name="to_world">
            <matrix value="0.0 0.001489032176323235 0.0 -0.5 -0.0015072739915922284 0.0 0.0 -0.20000000298023224 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_006">
        <transform name="to_world">
            <matrix value="0.0 0.001471053110435605 0.0 -0.5 -0.001471053110435605 0.0 0.0 -0.10000000149011612 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_007">
        <transform name="to_world">
            <matrix value="0.0 0.0014694188721477985 0.0 -0.5 -0.0014621264999732375 0.0 0.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_008">
        <transform name="to_world">
            <matrix value="0.0 0.001471053110435605 0.0 -0.5 -0.001471053110435605 0.0 0.0 0.10000000149011612 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_009">
        <transform name="to_world">
            <matrix value="0.0 0.001489032176323235 0.0 -0.5 -0.0015072739915922284 0.0 0.0 0.20000000298023224 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_010">
        <transform name="to_world">
            <matrix value="0.0 0.0014627317432314157 0.0 -0.6000000238418579 -0.0014916994841769338 0.0 0.0 -0.20000000298023224 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_011">
        <transform name="to_world">
            <matrix value="0.0 0.0014621264999732375 0.0 -0.6000000238418579 -0.0014694188721477985 0.0 0.0 -0.10000000149011612 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_012">
        <transform name="to_world">
            <matrix value="0.0 0.0014619184657931328 0.0 -0.6000000238418579 -0.0014619184657931328 0.0 0.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_013">
        <transform name="to_world">
            <matrix value="0.0 0.0014621264999732375 0.0 -0.6000000238418579 -0.0014694188721477985 0.0 0.0 0.10000000149011612 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_014">
        <transform name="to_world">
            <matrix value="0.0 0.0014627317432314157 0.0 -0.6000000238418579 -0.0014916994841769338 0.0 0.0 0.20000000298023224 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
        <emitter type="area" name="emitter">
            <texture type="bitmap" name="radiance">
                <string name="filename" value="textures/spot_014.exr"/>
                <boolean name="raw" value="true"/>
                <string name="wrap_mode" value="clamp"/>
            </texture>
        </emitter>
    </shape>
    <shape type="rectangle" id="spot_015">
        <transform name="to_world">
            <matrix value="0.0 0.001489032176323235 0.0 -0.699999988079071 -0.0015072739915922284 0.0 0.0 -0.20000000298023224 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_016">
        <transform name="to_world">
            <matrix value="0.0 0.001471053110435605 0.0 -0.699999988079071 -0.001471053110435605 0.0 0.0 -0.10000000149011612 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_017">
        <transform name="to_world">
            <matrix value="0.0 0.0014694188721477985 0.0 -0.699999988079071 -0.0014621264999732375 0.0 0.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_018">
        <transform name="to_world">
            <matrix value="0.0 0.001471053110435605 0.0 -0.699999988079071 -0.001471053110435605 0.0 0.0 0.10000000149011612 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_019">
        <transform name="to_world">
            <matrix value="0.0 0.001489032176323235 0.0 -0.699999988079071 -0.0015072739915922284 0.0 0.0 0.20000000298023224 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_020">
        <transform name="to_world">
            <matrix value="0.0 0.0014979703119024634 0.0 -0.800000011920929 -0.0014979703119024634 0.0 0.0 -0.20000000298023224 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_021">
        <transform name="to_world">
            <matrix value="0.0 0.0015072739915922284 0.0 -0.800000011920929 -0.001489032176323235 0.0 0.0 -0.10000000149011612 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_022">
        <transform name="to_world">
            <matrix value="0.0 0.0014916994841769338 0.0 -0.800000011920929 -0.0014627317432314157 0.0 0.0 0.0 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_023">
        <transform name="to_world">
            <matrix value="0.0 0.0015072739915922284 0.0 -0.800000011920929 -0.001489032176323235 0.0 0.0 0.10000000149011612 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
    <shape type="rectangle" id="spot_024">
        <transform name="to_world">
            <matrix value="0.0 0.0014979703119024634 0.0 -0.800000011920929 -0.0014979703119024634 0.0 0.0 0.20000000298023224 0.0 0.0 1.0 0.0 0.0 0.0 0.0 1.0"/>
        </transform>
        <bsdf type="diffuse" name="bsdf">
            <texture type="uniform" name="reflectance">
                <float name="value" value="0.8"/>
            </texture>
        </bsdf>
    </shape>
</scene>
